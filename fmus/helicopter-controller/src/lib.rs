//! `LearningController.fmu`: the learning controller of the [`environments::Helicopter`]
//! (docs/design.md §3, §4.2).

fmi2::export_fmu!(fmu_controller::ControllerFmu<environments::Helicopter>);
