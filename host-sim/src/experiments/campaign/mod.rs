//! Monte Carlo push campaigns: many closed-loop pushes, each with its own sampled push and model
//! errors, and what fraction the controller recovers from.
//!
//! A campaign is a TOML spec of uniform ranges (`[lo, hi]`; `lo == hi` is a constant) for the
//! push and for the plant's departures from the controller's model. Run `k` of a campaign draws
//! every one of its values from its own generator, seeded from the campaign seed and `k` alone,
//! so any run is reproduced by its index (`host-sim campaign SPEC --only-run K`) and any slice of
//! the runs (`--shard K/N`) gives the same records as the whole campaign does. [`summarise`]
//! depends on the sorted records only: merged shards give the single process's summary to the
//! byte.

mod io;
pub mod plot;
mod run;
mod sample;
mod spec;
mod summary;

pub use io::*;
pub use run::*;
pub use sample::*;
pub use spec::*;
pub use summary::*;

#[cfg(test)]
mod tests {
    use super::*;

    use crate::harness::push::PushArgs;

    #[test]
    fn sectors_and_step_classes_split_at_their_edges() {
        // Sector k spans 45k ± 22.5° whatever the turn the heading is written in.
        for (h, k) in [
            (0.0, 0),
            (22.4, 0),
            (22.6, 1),
            (-22.4, 0),
            (-22.6, 7),
            (90.0, 2),
            (180.0, 4),
            (-180.0, 4),
            (-135.0, 5),
            (-90.0, 6),
            (315.0, 7),
            (-315.0, 1),
        ] {
            assert_eq!(heading_sector(h), k, "{h}°");
        }
        assert_eq!(
            [0, 1, 2, 3, 7].map(step_class),
            [0, 1, 2, 3, 3],
            "3 or more steps are one class"
        );
    }

    #[test]
    fn the_summary_counts_each_class_with_its_wilson_interval() {
        let spec = Spec::from_toml(
            "runs = 6\nseed = 3\nafter_s = 1.0\n[push]\nimpulse_ns = [40.0, 60.0]\n\
             heading_deg = [0.0, 0.0]\nduration_s = [0.1, 0.1]\nstart_s = [1.0, 1.0]\n",
        )
        .unwrap();
        // (heading, steps, recovered) by hand: two standing forward (both up), a forward
        // step (up), two left with two steps (one up), a backward three-step run (down).
        let runs = [
            (0.0, 0, true),
            (10.0, 0, true),
            (-5.0, 1, true),
            (90.0, 2, true),
            (100.0, 2, false),
            (170.0, 3, false),
        ];
        let records: Vec<Record> = runs
            .iter()
            .enumerate()
            .map(|(k, &(h, steps, recovered))| {
                let mut params = sample(&spec, k, &[]);
                params.push.heading_deg = h;
                let mut outcome = failed(false, None);
                outcome.steps = steps;
                outcome.recovered = recovered;
                Record {
                    run: k,
                    params,
                    outcome,
                }
            })
            .collect();
        let s = summarise(&spec, &records);
        let counts = |g: &[Group]| g.iter().map(|g| (g.runs, g.recovered)).collect::<Vec<_>>();
        assert_eq!(counts(&s.by_steps), [(2, 2), (1, 1), (2, 1), (1, 0)]);
        let stepped = s.stepped.as_ref().unwrap();
        assert_eq!((stepped.runs, stepped.recovered), (4, 2));
        assert_eq!(
            (stepped.wilson95_low, stepped.wilson95_high),
            wilson95(2, 4)
        );
        let two = s.two_or_more_steps.as_ref().unwrap();
        assert_eq!((two.runs, two.recovered), (3, 1));
        assert_eq!(
            counts(&s.by_heading),
            [
                (3, 3),
                (0, 0),
                (2, 1),
                (0, 0),
                (1, 0),
                (0, 0),
                (0, 0),
                (0, 0)
            ]
        );
        assert_eq!(
            counts(&s.stepped_by_heading),
            [
                (1, 1),
                (0, 0),
                (2, 1),
                (0, 0),
                (1, 0),
                (0, 0),
                (0, 0),
                (0, 0)
            ]
        );
        let md = markdown(&s, &records, &|k| format!("run {k}"));
        assert!(md.contains("| stepped | 4 | 2 | 50.0 % |"), "{md}");
        assert!(md.contains("| left | 2 | 1 | 50.0 % |"), "{md}");
        assert!(s.headline().contains("stepped: 2 of 4 (50.0 %"));
    }

    /// The rank statistic against counting the pairs by hand.
    #[test]
    fn auc_counts_the_pairs_where_the_failed_value_is_larger() {
        assert_eq!(auc(&[3.0, 4.0], &[1.0, 2.0]), 1.0);
        assert_eq!(auc(&[1.0, 2.0], &[3.0, 4.0]), 0.0);
        // (1, 3) against (2, 4): only 3 > 2 of the four pairs.
        assert_eq!(auc(&[1.0, 3.0], &[2.0, 4.0]), 0.25);
        // Ties count half: (2) against (2, 1): 0.5 + 1 of 2 pairs.
        assert_eq!(auc(&[2.0], &[2.0, 1.0]), 0.75);
        assert_eq!(auc(&[], &[1.0]), 0.5);
    }

    /// A spec of only the run count and the impulse gets the documented defaults: the same
    /// campaign as one that writes them out.
    #[test]
    fn a_spec_of_runs_and_impulses_gets_push_s_defaults() {
        let short = Spec::from_toml("runs = 4\n[push]\nimpulse_ns = [30.0, 50.0]\n").unwrap();
        let a = PushArgs::default();
        let long = Spec::from_toml(&format!(
            "runs = 4\nseed = 1\nafter_s = {}\n[push]\nimpulse_ns = [30.0, 50.0]\n\
             heading_deg = [-180.0, 180.0]\nduration_s = [{d}, {d}]\nstart_s = [{s}, {s}]\n",
            a.after_s,
            d = a.push().duration_s,
            s = a.push().start_s,
        ))
        .unwrap();
        assert_eq!(short, long);
        assert_eq!(short.model, ModelDist::default());
        assert_eq!(short.controller, ControllerSpec::default());
        // The impulse stays required, and the error names it.
        let err = Spec::from_toml("runs = 4\n[push]\n")
            .unwrap_err()
            .to_string();
        assert!(err.contains("impulse_ns"), "{err}");
    }
}
