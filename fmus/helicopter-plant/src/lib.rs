//! `HelicopterPlant.fmu`: the [`environments::Helicopter`] plant (docs/design.md §2, §4.1).

fmi2::export_fmu!(fmu_plant::PlantFmu<environments::Helicopter>);
