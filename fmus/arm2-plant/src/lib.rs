//! `Arm2Plant.fmu`: the [`environments::Arm2`] plant.

fmi2::export_fmu!(fmu_plant::PlantFmu<environments::Arm2>);
