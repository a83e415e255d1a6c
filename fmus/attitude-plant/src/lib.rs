//! `AttitudePlant.fmu`: the [`environments::Attitude`] plant.

fmi2::export_fmu!(fmu_plant::PlantFmu<environments::Attitude>);
