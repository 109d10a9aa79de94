//! Remote deployment: the plant and the controller in two network namespaces joined by a veth
//! pair close the loop over Zenoh TCP (`sbw node` started by hand, the plant starting when
//! the controller announced Ready), and the metrics equal `sbw sim`'s.
//!
//! Needs root and `ip netns`; skipped with a message elsewhere. The namespaces (and with them
//! the veth pair) are deleted at the end, also when the test fails.

#[path = "run_support.rs"]
mod support;

use std::process::{Command, Stdio};

use sbw_launch::netns::{End, VethLink};
use std::time::Duration;

use support::*;

/// Two namespaces (a, b) and a veth pair; deleted on drop.
struct Netns {
    a: String,
    b: String,
    _link: VethLink,
}

impl Netns {
    fn create(tag: &str, subnet: u8) -> Result<Netns, String> {
        let end = |side: &str, host: u8| End {
            netns: Some(format!("sbw{}{tag}", side.to_uppercase())),
            dev: format!("v{side}{tag}"),
            addr: format!("10.231.{subnet}.{host}"),
        };
        let link = VethLink::create(end("a", 1), end("b", 2)).map_err(|e| format!("{e:#}"))?;
        Ok(Netns {
            a: link.a.netns.clone().unwrap_or_default(),
            b: link.b.netns.clone().unwrap_or_default(),
            _link: link,
        })
    }
}

fn node_config(
    name: &str,
    id: u32,
    rig: &str,
    scenario: &std::path::Path,
    zenoh: &str,
    extra: &str,
) -> String {
    format!(
        "name = \"{name}\"\nrig = \"{rig}\"\nnode_id = {id}\nscenario = \"{}\"\n[sources]\nsensor = [1]\ncommand = [2]\n[bus]\ntransport = \"zenoh\"\n[bus.zenoh]\nmulticast_scouting = false\n{zenoh}\n{extra}",
        scenario.display()
    )
}

#[test]
fn plant_and_controller_in_two_namespaces_over_zenoh_tcp() {
    alone(
        "plant_and_controller_in_two_namespaces_over_zenoh_tcp",
        || {
            let tag = format!("{}", std::process::id() % 100_000);
            let subnet = (std::process::id() % 200) as u8 + 20;
            let ns = match Netns::create(&tag, subnet) {
                Ok(ns) => ns,
                Err(e) => {
                    eprintln!(
                        "SKIPPED: network namespaces unavailable here ({e}; needs root and iproute2)"
                    );
                    return;
                }
            };
            let dir = tempfile::tempdir().unwrap();
            let scenario = short_scenario(dir.path());
            let sim = sim_json(&scenario);
            let rig = unique("n");
            let plant_ep = format!("tcp/10.231.{subnet}.1:7447");
            let result = dir.path().join("result.json");
            let plant_cfg = dir.path().join("plant.toml");
            std::fs::write(
            &plant_cfg,
            node_config(
                "plant",
                1,
                &rig,
                &scenario,
                &format!("listen = [\"{plant_ep}\"]"),
                &format!(
                    "[plant]\nmode = \"lockstep\"\nstart = \"ready\"\nwait_for = [\"controller\"]\nresult = \"{}\"\n",
                    result.display()
                ),
            ),
        )
        .unwrap();
            let ctrl_cfg = dir.path().join("controller.toml");
            std::fs::write(
                &ctrl_cfg,
                node_config(
                    "controller",
                    2,
                    &rig,
                    &scenario,
                    &format!("connect = [\"{plant_ep}\"]"),
                    // Lockstep, as the launcher configures it: no SampleWatchdog (a paused lockstep
                    // plant is not a fault). With the default (3 periods) a loaded machine made the
                    // metrics differ from `sbw sim` in the 8th decimal, 2 runs in ~14.
                    "[controller]\nsafe_after_missed = 0\n",
                ),
            )
            .unwrap();

            let exe = env!("CARGO_BIN_EXE_sbw");
            let mut p = Command::new("ip");
            p.args(["netns", "exec", &ns.a, exe, "node", "plant", "--config"])
                .arg(&plant_cfg);
            p.stdin(Stdio::null()).stdout(Stdio::null());
            let plant = Guard::spawn(p, "plant in netns A");
            let mut c = Command::new("ip");
            c.args([
                "netns",
                "exec",
                &ns.b,
                exe,
                "node",
                "controller",
                "--config",
            ])
            .arg(&ctrl_cfg);
            c.stdin(Stdio::null()).stdout(Stdio::null());
            let controller = Guard::spawn(c, "controller in netns B");

            let out = plant.wait(Duration::from_secs(600));
            assert!(out.status.success(), "plant failed: {:?}", out.status);
            // The plant's Control::Stop ends the controller.
            let out = controller.wait(Duration::from_secs(60));
            assert!(out.status.success(), "controller failed: {:?}", out.status);

            let text = std::fs::read_to_string(&result).expect("plant result");
            let r: sbw_nodes::result::PlantResult = serde_json::from_str(&text).unwrap();
            let mut got =
                serde_json::to_value(sbw_sim::output::SimJson::of(&r.to_run_result())).unwrap();
            got.as_object_mut().unwrap().remove("wall_s");
            assert_eq!(got, sim, "the loop across namespaces differs from sbw sim");
            drop(ns);
        },
    );
}
