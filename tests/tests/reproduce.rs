//! The paper reproduction through the `sbw` library: Tables 2-3 within 1 % of the paper, the
//! AIT2FLSC better than the AT1FLSC in every window, and the Table 4 story (similar to NASTSM
//! before the friction change, better after). The dev profile optimises our crates, so these
//! 180-200 s simulations run in a few seconds even in a debug build.

use sbw_studies::progress::Progress;
use sbw_studies::reproduce::{TOLERANCE, analyse, run_experiments};

#[test]
fn tables_2_and_3_within_tolerance_and_ait2fls_better_in_every_window() {
    let results =
        run_experiments(&["env1", "env2"], None, false, &Progress::hidden()).expect("runs");
    assert_eq!(results.len(), 4);
    assert!(results.iter().all(|(_, r)| r.diverged.is_none()));
    let rep = analyse(results, 0.0);
    let entries: Vec<_> = rep
        .comparisons
        .iter()
        .filter(|c| c.table == "table2" || c.table == "table3")
        .collect();
    // 2 tables x 2 controllers x 4 metrics x 6 windows.
    assert_eq!(entries.len(), 96);
    let outside: Vec<String> = entries
        .iter()
        .filter(|c| c.within_tolerance != Some(true))
        .map(|c| {
            format!(
                "{} {} {} {}: paper {:.3e}, ours {:?}",
                c.table, c.controller, c.window, c.metric, c.paper, c.ours
            )
        })
        .collect();
    assert!(
        outside.is_empty(),
        "outside ±{} %: {outside:#?}",
        TOLERANCE * 100.0
    );
    assert_eq!(rep.tables_2_3_within, (96, 96));
    for id in ["env1", "env2"] {
        let claim = rep
            .claims
            .iter()
            .find(|c| c.experiment == id)
            .expect("claim");
        assert!(claim.holds, "{id}: {} ({})", claim.claim, claim.detail);
    }
}

#[test]
fn table4_cases_tell_the_papers_story() {
    let results =
        run_experiments(&["case1", "case2"], None, false, &Progress::hidden()).expect("runs");
    let rep = analyse(results, 0.0);
    let claims: Vec<_> = rep
        .claims
        .iter()
        .filter(|c| c.experiment.starts_with("case"))
        .collect();
    assert_eq!(claims.len(), 4);
    for c in claims {
        assert!(c.holds, "{}: {} ({})", c.experiment, c.claim, c.detail);
    }
}
