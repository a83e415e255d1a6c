//! `AttitudeLearningController.fmu`: the learning controller of the
//! [`environments::Attitude`].

fmi2::export_fmu!(fmu_controller::ControllerFmu<environments::Attitude>);
