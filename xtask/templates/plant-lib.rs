//! `{{Name}}Plant.fmu`: the [`environments::{{Name}}`] plant.

fmi2::export_fmu!(fmu_plant::PlantFmu<environments::{{Name}}>);
