//! The floor must be the same computation as the FMUs: its final state equals the reference's.

#[test]
fn floor_reproduces_the_reference_final_state() {
    let path = bench::seed42_network_path()
        .parent()
        .unwrap()
        .join("default_on/metrics.json");
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let want: Vec<f64> = metrics["final_state_at_T"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let net = bench::seed42_network_path();
    let run = bench::run_floor::<environments::Helicopter>(true, Some(&net), 25_000, 1e-3).unwrap();
    for (got, want) in run.final_state.iter().zip(&want) {
        assert!((got - want).abs() <= 1e-12, "{got} vs {want}");
    }
}
