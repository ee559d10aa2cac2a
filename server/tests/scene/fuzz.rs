//! Thousands of random actions from random states: no panic, no NaN, everything stays in the
//! world or is reported, every action ends still, and determinism holds on a sample.

use tal_server::scene::MAX_ACTION_TICKS;
use tal_server::scene::random_walk::{WalkConfig, random_walk};

#[test]
fn random_actions_from_random_states_stay_sane() {
    for seed in [11, 12] {
        let cfg = WalkConfig {
            seed,
            actions: 2500,
            check_every: 25,
            ..WalkConfig::default()
        };
        let mut escaped_reported = 0;
        let report = random_walk(&cfg, |scene, outcome, _| {
            let escaped = scene.escaped();
            assert_eq!(
                escaped, outcome.escaped,
                "escapes are reported in the outcome"
            );
            escaped_reported += escaped.len();
            assert!(
                outcome.ticks <= MAX_ACTION_TICKS,
                "{:?} took {} ticks",
                outcome.action,
                outcome.ticks
            );
            for node in &scene.observe().nodes {
                assert!(
                    node.position
                        .iter()
                        .chain(&node.orientation)
                        .all(|v| v.is_finite()),
                    "{} is not finite",
                    node.name
                );
            }
        });
        assert_eq!(report.actions, 2500);
        assert!(
            report.ok > 500,
            "a random walk succeeds often enough to explore: {report:?}"
        );
        assert_eq!(report.non_finite, 0);
        assert_eq!(report.not_still, 0, "every action ends still: {report:?}");
        assert_eq!(
            report.escapes, 0,
            "nothing leaves the house's grounds: {report:?}"
        );
        assert_eq!(escaped_reported, 0);
        assert_eq!(report.determinism_checks, 100);
        assert_eq!(report.determinism_failures, 0);
        assert_eq!(
            report.failures_that_changed_the_world, 0,
            "a failed action leaves the world as it was"
        );
    }
}
