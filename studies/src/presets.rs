//! Ready-made studies for `sbw sweep --preset NAME`.
//!
//! - `fairness`: where does the AIT2FLSC's advantage over the AT1FLSC come from? With the paper's
//!   Θ(0) and membership functions the fuzzy output is nearly linear near zero error, so the two
//!   systems differ mostly by their effective gain ∂τ̂/∂ê at ê = 0 (paper-notes.md, last
//!   section). The study runs AIT2FLSC, AT1FLSC, and an AT1FLSC whose Θ(0) (and projection
//!   bound M) is scaled so that its gain at ê = 0 equals the AIT2FLSC's ("gain-matched"), each
//!   with the adaptation on and off (γ1 = 0 freezes Θ) and with the friction on and off. If the
//!   gain-matched AT1FLSC closes most of the gap, the footprint of uncertainty is not what makes
//!   the difference.
//! - `sampling-period`: the control period Ts from 1e-4 to 1e-3 s, then 2e-3, 5e-3 and 1e-2 s,
//!   for AIT2FLSC and AT1FLSC on Environment 1 (paper-notes expected divergence at 1e-3 s for
//!   a continuously evaluated law; the sampled law of sbw-controller holds up to 5e-3 s; runs
//!   that diverge are reported as diverged).
//!
//! Both default to `paper-env1.toml` (compiled in); `sbw sweep SCENARIO --preset NAME` uses
//! another base.

use std::path::Path;

use anyhow::{Context, Result, bail};

use sbw_controller::ait2fls::Ait2flsConfig;
use sbw_controller::fuzzy::{FuzzyType, TskFls};

use crate::reproduce::experiments::EXPERIMENTS;
use crate::sweep::spec::{Axis, Level, SweepSpec, controller_level};
use crate::sweep::tree::scenario_tree;
use sbw_sim::scenario::{ControllerKind, Scenario};

/// Names of the presets.
pub const PRESETS: [&str; 2] = ["fairness", "sampling-period"];

fn base(scenario: Option<&Path>) -> Result<Scenario> {
    match scenario {
        Some(p) => Scenario::load(p).map_err(anyhow::Error::new),
        None => {
            let e = &EXPERIMENTS[0];
            Scenario::from_toml_str(e.source, e.file).map_err(anyhow::Error::new)
        }
    }
}

/// ∂ŷ/∂ê1 at ê = 0 (central difference) of the fuzzy system of `cfg` with `fuzzy_type`.
pub fn gain_at_zero(cfg: &Ait2flsConfig, fuzzy_type: FuzzyType) -> Result<f64> {
    let mut fls = TskFls::new(&cfg.rule_base, cfg.type_reducer, fuzzy_type)
        .context("building the fuzzy system for the gain match")?;
    let h = 1e-5;
    let hi = fls
        .eval(&[h, 0.0], &cfg.theta0)
        .context("evaluating the fuzzy system")?
        .y();
    let lo = fls
        .eval(&[-h, 0.0], &cfg.theta0)
        .context("evaluating the fuzzy system")?
        .y();
    Ok((hi - lo) / (2.0 * h))
}

/// Factor c for Θ(0) of the AT1FLSC so that its gain at ê = 0 equals the AIT2FLSC's.
pub fn gain_match_factor(cfg: &Ait2flsConfig) -> Result<f64> {
    let it2 = gain_at_zero(cfg, FuzzyType::It2)?;
    let t1 = gain_at_zero(cfg, FuzzyType::Type1Upper)?;
    if !(t1.is_finite() && it2.is_finite()) || t1 == 0.0 {
        bail!("the type-1 fuzzy system has no gain at ê = 0 (∂ŷ/∂ê1 = {t1}): cannot gain-match");
    }
    Ok(it2 / t1)
}

fn level(label: &str, assignments: Vec<(&str, toml::Value)>) -> Level {
    Level {
        label: label.to_owned(),
        x: None,
        assignments: assignments
            .into_iter()
            .map(|(p, v)| (p.to_owned(), v))
            .collect(),
    }
}

fn fairness(scenario: &Scenario) -> Result<SweepSpec> {
    let (ait2, _) = scenario.controller.fuzzy_config(ControllerKind::Ait2fls);
    let (at1, _) = scenario.controller.fuzzy_config(ControllerKind::At1fls);
    let c = gain_match_factor(&ait2)?;
    let matched = Ait2flsConfig {
        theta0: at1.theta0.iter().map(|t| t * c).collect(),
        projection_bound: at1.projection_bound * c.max(1.0),
        ..at1.clone()
    };
    let as_value = |cfg: &Ait2flsConfig| {
        toml::Value::try_from(cfg).context("serialising a controller section")
    };
    let ait2_v = as_value(&ait2)?;
    let at1_v = as_value(&at1)?;
    let matched_v = as_value(&matched)?;
    let frozen = |mut v: toml::Value| {
        if let Some(t) = v.as_table_mut() {
            t.insert("gamma1".into(), toml::Value::Float(0.0));
        }
        v
    };
    let no_friction: toml::Value = toml::from_str::<toml::Table>(
        "segments = [{ start = 0.0, model = \"viscous\", sigma2 = 0.0 }]",
    )
    .context("the friction-off table")?
    .into();
    let mut levels = Vec::new();
    for friction in [true, false] {
        for adapt in [true, false] {
            let tag = format!(
                "{}, {}",
                if adapt {
                    "adaptive"
                } else {
                    "Θ frozen (γ1 = 0)"
                },
                if friction { "friction" } else { "no friction" }
            );
            for (name, kind, section, value) in [
                (
                    "AIT2FLSC",
                    ControllerKind::Ait2fls,
                    "controller.ait2fls",
                    &ait2_v,
                ),
                (
                    "AT1FLSC",
                    ControllerKind::At1fls,
                    "controller.at1fls",
                    &at1_v,
                ),
                (
                    "AT1FLSC gain-matched",
                    ControllerKind::At1fls,
                    "controller.at1fls",
                    &matched_v,
                ),
            ] {
                let v = if adapt {
                    value.clone()
                } else {
                    frozen(value.clone())
                };
                let mut a = vec![
                    (
                        "controller.default",
                        toml::Value::String(kind.name().into()),
                    ),
                    (section, v),
                ];
                if !friction {
                    a.push(("plant.friction", no_friction.clone()));
                }
                levels.push(level(&format!("{name}, {tag}"), a));
            }
        }
    }
    Ok(SweepSpec {
        title: format!("fairness study on {}", scenario.name),
        description: format!(
            "Where does the IT2 advantage come from? The gain of the fuzzy output at ê = 0 is {:.4e} \
             (IT2) against {:.4e} (type-1, upper MFs) with Θ(0) = {:?}; the gain-matched AT1FLSC \
             scales Θ(0) by c = {c:.4}.",
            gain_at_zero(&ait2, FuzzyType::It2)?,
            gain_at_zero(&ait2, FuzzyType::Type1Upper)?,
            ait2.theta0
        ),
        base: scenario_tree(scenario)?,
        axes: vec![Axis {
            name: "variant".into(),
            levels,
        }],
        seeds: vec![scenario.seed],
    })
}

fn sampling_period(scenario: &Scenario) -> Result<SweepSpec> {
    // The brief's range 1e-4..1e-3 s, then further out to show where the sampled law breaks.
    let ts = [1e-4, 2e-4, 2.5e-4, 4e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2];
    Ok(SweepSpec {
        title: format!("sampling-period study on {}", scenario.name),
        description:
            "Control period Ts from 1e-4 to 1e-3 s (the plant is integrated with substeps \
                      ≤ 1e-4 s whatever Ts); runs that diverge are reported as diverged."
                .into(),
        base: scenario_tree(scenario)?,
        axes: vec![
            Axis {
                name: "ts".into(),
                levels: ts
                    .iter()
                    .map(|&t| Level {
                        label: format!("{t:e}"),
                        x: Some(t),
                        assignments: vec![("ts".into(), toml::Value::Float(t))],
                    })
                    .collect(),
            },
            Axis {
                name: "controller".into(),
                levels: vec![
                    controller_level(ControllerKind::Ait2fls),
                    controller_level(ControllerKind::At1fls),
                ],
            },
        ],
        seeds: vec![scenario.seed],
    })
}

/// The preset `name`, on `scenario` (default: paper-env1).
pub fn preset(name: &str, scenario: Option<&Path>) -> Result<SweepSpec> {
    match name {
        "fairness" => fairness(&base(scenario)?),
        "sampling-period" => sampling_period(&base(scenario)?),
        other => bail!("unknown preset `{other}` (known: {})", PRESETS.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gain_match_of_the_section5_sets() {
        let cfg = Ait2flsConfig::section5();
        let it2 = gain_at_zero(&cfg, FuzzyType::It2).unwrap();
        let t1 = gain_at_zero(&cfg, FuzzyType::Type1Upper).unwrap();
        // Odd consequents and symmetric sets: increasing outputs, and the IT2 one is steeper.
        assert!(t1 > 0.0 && it2 > t1, "it2 {it2}, t1 {t1}");
        let c = gain_match_factor(&cfg).unwrap();
        let matched = Ait2flsConfig {
            theta0: cfg.theta0.iter().map(|t| t * c).collect(),
            ..cfg.clone()
        };
        let g = gain_at_zero(&matched, FuzzyType::Type1Upper).unwrap();
        assert!((g - it2).abs() < 1e-6 * it2, "{g} vs {it2}");
    }

    #[test]
    fn presets_build_valid_variants() {
        for name in PRESETS {
            let spec = preset(name, None).unwrap();
            let levels: Vec<usize> = spec.axes.iter().map(|_| 0).collect();
            crate::sweep::variant_scenario(&spec, &levels, 0).unwrap();
            let last: Vec<usize> = spec.axes.iter().map(|a| a.levels.len() - 1).collect();
            let s = crate::sweep::variant_scenario(&spec, &last, 0).unwrap();
            if name == "fairness" {
                assert_eq!(spec.axes[0].levels.len(), 12);
                assert_eq!(s.controller.default, ControllerKind::At1fls);
                assert_eq!(s.controller.at1fls.as_ref().map(|c| c.gamma1), Some(0.0));
                assert_eq!(s.plant.friction.segments.len(), 1);
            }
        }
        assert!(preset("nope", None).is_err());
    }
}
