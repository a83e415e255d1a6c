//! Property tests of the network-file reader through its public API only
//! (`Network::from_json_str`, `Network::from_json_file`): random and mutated inputs never panic;
//! they parse into a network whose shapes agree, or are refused with an error.
//!
//! Bounded runs here (a few hundred cases); the `#[ignore]`d `_long` variant runs 200,000:
//! `cargo test --release -p helicopter-controller --test network_fuzz -- --ignored`.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use learning_controller::Network;

fn seed() -> String {
    let bounds = [[-1.0, 1.0]; 4];
    Network::random(7, 5, 3, &bounds, &bounds, 2)
        .unwrap()
        .to_json_string()
}

#[derive(Debug, Clone)]
enum Mutation {
    Flip(usize, u8),
    Insert(usize, String),
    Delete(usize, usize),
    Repeat(usize, usize, usize),
    Truncate(usize),
}

fn fragment() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("[".to_owned()),
        Just("]".to_owned()),
        Just("{".to_owned()),
        Just("}".to_owned()),
        Just(",".to_owned()),
        Just("1e999".to_owned()),
        Just("-0".to_owned()),
        Just("NaN".to_owned()),
        Just("null".to_owned()),
        Just("\"Wc0\":[]".to_owned()),
        Just("\"critic_centers\":[[1,2],[3]]".to_owned()),
        Just("[".repeat(200)),
        "[0-9eE.,+\\-\\[\\]{}\": ]{0,24}",
        "\\PC{0,8}",
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (any::<usize>(), fragment()).prop_map(|(i, f)| Mutation::Insert(i, f)),
        (any::<usize>(), 0..64usize).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<usize>(), 1..300usize, 1..20usize).prop_map(|(i, n, k)| Mutation::Repeat(i, n, k)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn apply(text: &str, mutations: &[Mutation]) -> String {
    let mut b = text.as_bytes().to_vec();
    for m in mutations {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % (len + 1) };
        match m {
            Mutation::Flip(i, v) if !b.is_empty() => {
                let i = i % b.len();
                b[i] = *v;
            }
            Mutation::Flip(..) => {}
            Mutation::Insert(i, f) => {
                let i = at(*i, b.len());
                b.splice(i..i, f.bytes());
            }
            Mutation::Delete(i, n) => {
                let i = at(*i, b.len());
                let end = (i + n).min(b.len());
                b.drain(i..end);
            }
            Mutation::Repeat(i, n, k) => {
                let i = at(*i, b.len());
                let end = (i + n).min(b.len());
                let slice = b[i..end].to_vec();
                for _ in 0..*k {
                    b.splice(end..end, slice.iter().copied());
                }
            }
            Mutation::Truncate(i) => {
                let i = at(*i, b.len());
                b.truncate(i);
            }
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

fn exercise(json: &str) -> Result<(), TestCaseError> {
    if let Ok(net) = Network::from_json_str(json) {
        let dim = net.critic_centers.ncols();
        prop_assert!(dim > 0 && dim % 2 == 0);
        prop_assert_eq!(net.actor_centers.ncols(), dim);
        prop_assert_eq!(net.wc0.len(), net.nc());
        prop_assert_eq!(net.wa0.shape(), (net.na(), dim / 2));
        prop_assert!(net.critic_centers.iter().all(|v| v.is_finite()));
        // What parses writes back to the same network.
        prop_assert_eq!(
            Network::from_json_str(&net.to_json_string()).ok(),
            Some(net)
        );
    }
    Ok(())
}

fn run(cases: u32, strategy: impl Strategy<Value = String>) {
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    runner.run(&strategy, |json| exercise(&json)).unwrap();
}

fn mutated() -> impl Strategy<Value = String> {
    let seed = seed();
    prop::collection::vec(mutation(), 1..8).prop_map(move |m| apply(&seed, &m))
}

#[test]
fn the_seed_parses() {
    Network::from_json_str(&seed()).unwrap();
}

#[test]
fn mutated_network_files_never_panic() {
    run(300, mutated());
}

#[test]
fn random_text_never_panics() {
    run(
        300,
        prop_oneof![
            "\\PC{0,200}",
            prop::collection::vec(fragment(), 0..40).prop_map(|v| v.concat()),
        ],
    );
}

#[test]
fn files_with_random_content_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("net.json");
    let mut runner = TestRunner::new(Config {
        cases: 50,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&prop::collection::vec(any::<u8>(), 0..400), |bytes| {
            std::fs::write(&path, &bytes).unwrap();
            let _ = Network::from_json_file(&path);
            Ok(())
        })
        .unwrap();
}

#[test]
#[ignore = "long: 200,000 mutated network files"]
fn mutated_network_files_never_panic_long() {
    run(200_000, mutated());
}
