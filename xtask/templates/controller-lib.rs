//! `{{Name}}LearningController.fmu`: the learning controller of the
//! [`environments::{{Name}}`] plant.

fmi2::export_fmu!(fmu_controller::ControllerFmu<environments::{{Name}}>);
