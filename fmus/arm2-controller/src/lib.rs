//! `Arm2LearningController.fmu`: the learning controller of the
//! [`environments::Arm2`].

fmi2::export_fmu!(fmu_controller::ControllerFmu<environments::Arm2>);
