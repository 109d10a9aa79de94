//! What a run left behind, read back: the MCAP recording (per-topic sequence continuity, node
//! statuses, which samples commands answered) and the process table (descendants of a run).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use anyhow::{Context, Result};
use sbw_schemas::{ActuatorCommand, CommandMode, ControllerTelemetry, NodeState, NodeStatus};
use serde::{Deserialize, Serialize};

use sbw_nodes::recorder::{Decoder, Envelope, RecordHeader, read_metadata};

/// Sequence continuity of one topic in the recording, over every source that published on it.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Continuity {
    /// Messages recorded.
    pub recorded: u64,
    /// Sequence numbers missing between the first and the last recorded one of each source
    /// incarnation (a counter that jumps backwards starts a new incarnation: a restarted node).
    pub missing: u64,
    /// Sequence numbers recorded twice within one incarnation.
    pub duplicates: u64,
    /// First sequence number of the first incarnation of each source.
    pub first: BTreeMap<u32, u32>,
    /// Last sequence number of the last incarnation of each source.
    pub last: BTreeMap<u32, u32>,
    /// Incarnations (restarts + 1) per source.
    pub incarnations: BTreeMap<u32, u32>,
}

#[derive(Debug, Default)]
struct SourceSeq {
    /// Recorded sequence numbers are multiples of this (telemetry thinned by the recorder,
    /// `telemetry_every`); 0 or 1: every one.
    step: u32,
    seen: BTreeSet<u32>,
    prev: Option<u32>,
    min: u32,
    max: u32,
    missing: u64,
    duplicates: u64,
    incarnations: u32,
    first: Option<u32>,
    /// Latest publisher timestamp of the incarnation (ns).
    newest_ns: u64,
}

impl SourceSeq {
    fn close(&mut self) {
        if !self.seen.is_empty() {
            let span = u64::from(self.max - self.min) / u64::from(self.step.max(1)) + 1;
            self.missing += span.saturating_sub(self.seen.len() as u64);
        }
        self.seen.clear();
    }

    /// One frame: its sequence number and its publisher's monotonic timestamp.
    fn push(&mut self, seq: u32, mono_ns: u64) {
        // A jump back starts a new incarnation (a restarted node) when it is too far for a
        // reorder window, goes back to 0 (every publisher starts there), or comes with a
        // timestamp newer than any of the incarnation: a reordered or duplicated frame keeps
        // the older stamp it was published with, a restarted publisher stamps the present.
        if let Some(p) = self.prev
            && seq < p
            && (p - seq > 64 || seq == 0 || mono_ns > self.newest_ns)
        {
            self.close();
            self.newest_ns = 0;
        }
        self.newest_ns = self.newest_ns.max(mono_ns);
        if self.seen.is_empty() {
            self.incarnations += 1;
            self.min = seq;
            self.max = seq;
        }
        self.first.get_or_insert(seq);
        if !self.seen.insert(seq) {
            self.duplicates += 1;
        }
        self.min = self.min.min(seq);
        self.max = self.max.max(seq);
        self.prev = Some(seq);
    }
}

/// One NodeStatus as recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatusAt {
    /// Publisher's monotonic time (ns).
    pub mono_ns: u64,
    /// The status.
    pub status: NodeStatus,
}

/// One command as recorded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandAt {
    /// Publisher's monotonic time (ns).
    pub mono_ns: u64,
    /// Sample it answers.
    pub answers: u32,
    /// Its mode.
    pub mode: CommandMode,
}

/// What the recording says.
#[derive(Debug, Default)]
pub struct Recording {
    /// Continuity per signal name (`sensor`, `command`, …, `status/<node>`).
    pub topics: BTreeMap<String, Continuity>,
    /// Statuses per node name, in recording order.
    pub statuses: BTreeMap<String, Vec<StatusAt>>,
    /// Commands, in recording order.
    pub commands: Vec<CommandAt>,
    /// Sensor sequence numbers recorded (what passed the recorder's E2E check).
    pub sensor_seqs: BTreeSet<u32>,
    /// Sample sequence numbers the telemetry answers.
    pub telemetry_answers: Vec<u32>,
    /// Sources seen on any topic.
    pub sources: BTreeSet<u32>,
    /// Messages that did not decode.
    pub undecodable: u64,
}

/// The recorder's `telemetry_every` from the file's `sbw` metadata record (1 if the file has
/// none, e.g. it was cut short).
fn telemetry_every(bytes: &[u8]) -> u32 {
    read_metadata(bytes)
        .ok()
        .and_then(|m| m.get("telemetry_every")?.parse().ok())
        .unwrap_or(1)
}

#[derive(Deserialize)]
struct HeaderOnly {
    header: RecordHeader,
}

/// The signal part of a topic name: `sbw/<rig>/sensor` → `sensor`, `sbw/<rig>/status/x` →
/// `status/x`.
fn signal_of(topic: &str) -> &str {
    topic.splitn(3, '/').nth(2).unwrap_or(topic)
}

impl Recording {
    /// The payload of one message's rows (their headers already read).
    fn take(
        &mut self,
        signal: &str,
        decoder: &mut Decoder,
        msg: &mcap::Message<'_>,
        headers: &[HeaderOnly],
    ) {
        let r = self;
        if signal == "sensor" {
            r.sensor_seqs
                .extend(headers.iter().map(|h| h.header.sequence));
        } else if signal == "command" {
            match decoder.rows::<Envelope<ActuatorCommand>>(msg) {
                Ok(rows) => r.commands.extend(rows.into_iter().map(|e| CommandAt {
                    mono_ns: e.header.mono_time_ns,
                    answers: e.message.answers,
                    mode: e.message.mode,
                })),
                Err(_) => r.undecodable += 1,
            }
        } else if signal == "telemetry" {
            match decoder.rows::<Envelope<ControllerTelemetry>>(msg) {
                Ok(rows) => r
                    .telemetry_answers
                    .extend(rows.into_iter().map(|e| e.message.answers)),
                Err(_) => r.undecodable += 1,
            }
        } else if let Some(node) = signal.strip_prefix("status/") {
            match decoder.rows::<Envelope<NodeStatus>>(msg) {
                Ok(rows) => {
                    let at = r.statuses.entry(node.to_owned()).or_default();
                    at.extend(rows.into_iter().map(|e| StatusAt {
                        mono_ns: e.header.mono_time_ns,
                        status: e.message,
                    }));
                }
                Err(_) => r.undecodable += 1,
            }
        }
    }

    /// Reads an MCAP file written by the recorder.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let mut r = Recording::default();
        let mut seqs: BTreeMap<(String, u32), SourceSeq> = BTreeMap::new();
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        let stream = mcap::MessageStream::new(&bytes)
            .with_context(|| format!("{}: not an MCAP file", path.display()))?;
        let mut decoder = Decoder::new();
        let telemetry_every = telemetry_every(&bytes);
        for msg in stream {
            let msg = msg.with_context(|| format!("{}: damaged MCAP record", path.display()))?;
            let signal = signal_of(&msg.channel.topic).to_owned();
            let Ok(headers) = decoder.rows::<HeaderOnly>(&msg) else {
                *counts.entry(signal.clone()).or_default() += 1;
                r.undecodable += 1;
                continue;
            };
            *counts.entry(signal.clone()).or_default() += headers.len() as u64;
            let step = if signal == "telemetry" {
                telemetry_every
            } else {
                1
            };
            for h in &headers {
                let h = &h.header;
                r.sources.insert(h.source);
                seqs.entry((signal.clone(), h.source))
                    .or_insert_with(|| SourceSeq {
                        step,
                        ..SourceSeq::default()
                    })
                    .push(h.sequence, h.mono_time_ns);
            }
            r.take(&signal, &mut decoder, &msg, &headers);
        }
        for ((signal, source), mut s) in seqs {
            s.close();
            let c = r.topics.entry(signal).or_default();
            c.missing += s.missing;
            c.duplicates += s.duplicates;
            c.first.insert(source, s.first.unwrap_or(0));
            c.last.insert(source, s.prev.unwrap_or(0));
            c.incarnations.insert(source, s.incarnations);
        }
        for (signal, n) in counts {
            r.topics.entry(signal).or_default().recorded = n;
        }
        Ok(r)
    }

    /// The last status of a node.
    pub fn last_status(&self, node: &str) -> Option<&NodeStatus> {
        self.statuses
            .get(node)
            .and_then(|v| v.last())
            .map(|s| &s.status)
    }

    /// Whether a node ever reported `state`.
    pub fn ever(&self, node: &str, state: NodeState) -> bool {
        self.statuses
            .get(node)
            .is_some_and(|v| v.iter().any(|s| s.status.state == state))
    }

    /// Sensor samples the recording does not hold that a command in mode Run or telemetry
    /// answers, each counted once (an E2E-rejected frame that reached the control law shows up here, and so does a
    /// sample lost on the way to the recorder alone).
    pub fn answers_to_unrecorded(&self) -> u64 {
        let run = self
            .commands
            .iter()
            .filter(|c| c.mode == CommandMode::Run)
            .map(|c| c.answers);
        // Distinct samples: a sample the controller received but the recorder lost is
        // answered twice, by a command and by telemetry.
        run.chain(self.telemetry_answers.iter().copied())
            .filter(|a| !self.sensor_seqs.contains(a))
            .collect::<BTreeSet<u32>>()
            .len() as u64
    }

    /// The longest silence of the command topic: (last command before it, first after it),
    /// publisher monotonic times (ns).
    pub fn longest_command_gap(&self) -> Option<(u64, u64)> {
        let mut times: Vec<u64> = self.commands.iter().map(|c| c.mono_ns).collect();
        times.sort_unstable();
        times
            .windows(2)
            .map(|w| (w[0], w[1]))
            .max_by_key(|(a, b)| b - a)
    }

    /// Time from the last command before the rig side first showed a safe reaction (state
    /// Degraded or SafeState, or a rise of its timeout or watchdog counters) to that status
    /// (ms), for reactions after `after_ns`.
    pub fn time_to_safe_ms(&self, rig_node: &str, after_ns: u64) -> Option<f64> {
        let statuses = self.statuses.get(rig_node)?;
        let mut prev: Option<&NodeStatus> = None;
        for s in statuses {
            let st = &s.status;
            let rose = prev.is_some_and(|p| {
                st.timeouts > p.timeouts
                    || st.interventions.watchdog_zero > p.interventions.watchdog_zero
                    || st.interventions.watchdog_disable > p.interventions.watchdog_disable
            });
            let safe = matches!(st.state, NodeState::Degraded | NodeState::SafeState);
            prev = Some(st);
            if s.mono_ns < after_ns || !(safe || rose) {
                continue;
            }
            let last_cmd = self
                .commands
                .iter()
                .filter(|c| c.mono_ns <= s.mono_ns)
                .map(|c| c.mono_ns)
                .max()?;
            return Some((s.mono_ns - last_cmd) as f64 * 1e-6);
        }
        None
    }
}

/// Processes whose parent is `pid` (from /proc), with their command lines.
pub fn children_of(pid: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Some(p) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: comm may hold spaces, so split after the last ')'.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            continue;
        };
        let mut f = rest.split_whitespace();
        let state = f.next().unwrap_or("");
        let ppid = f.next().and_then(|s| s.parse::<u32>().ok());
        if ppid == Some(pid) && state != "Z" {
            out.push((p, cmdline(p)));
        }
    }
    out
}

/// The command line of a process, arguments joined by spaces ("" if it is gone).
pub fn cmdline(pid: u32) -> String {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .map(|b| {
            b.split(|c| *c == 0)
                .filter(|s| !s.is_empty())
                .map(|s| String::from_utf8_lossy(s).into_owned())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_default()
}

/// Whether a process is alive (and not a zombie).
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rsplit_once(')')
            .and_then(|(_, r)| r.split_whitespace().next())
            .is_some_and(|st| st != "Z" && st != "X")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuity_counts_gaps_duplicates_and_restarts() {
        // Stamps: a frame is stamped when published, so a reordered or duplicated one keeps
        // its older stamp.
        let mut s = SourceSeq::default();
        for q in [0, 1, 2, 4, 4, 5, 3, 7] {
            s.push(q, u64::from(q) * 10);
        }
        // A short jump back (reordering) stays in the incarnation; 4 twice, 6 missing.
        assert_eq!(s.incarnations, 1);
        s.close();
        assert_eq!((s.missing, s.duplicates), (1, 1));
        let mut s = SourceSeq::default();
        for (t, q) in [0, 1, 2, 3, 0, 1].into_iter().enumerate() {
            s.push(q, t as u64 * 10);
        }
        s.close();
        assert_eq!(
            (s.incarnations, s.duplicates, s.missing),
            (2, 0, 0),
            "restart at 0"
        );
        let mut s = SourceSeq::default();
        for q in (0..100).chain([101, 101]) {
            s.push(q, u64::from(q) * 10);
        }
        for q in 0..10 {
            s.push(q, 5_000 + u64::from(q));
        }
        s.close();
        assert_eq!(s.incarnations, 2);
        assert_eq!(s.missing, 1, "100 is missing");
        assert_eq!(s.duplicates, 1);
        // Telemetry thinned to multiples of 10: only a missing multiple is missing.
        let mut s = SourceSeq {
            step: 10,
            ..SourceSeq::default()
        };
        for q in [0, 10, 20, 40, 50] {
            s.push(q, u64::from(q));
        }
        s.close();
        assert_eq!((s.missing, s.incarnations), (1, 1), "30 is missing");
    }

    #[test]
    fn a_restart_whose_first_frame_was_missed_is_a_new_incarnation() {
        // A slow topic (a status at 10 Hz): 14 frames, a restart, and the new publisher's
        // frame 0 never reached the recorder. Its 1.. are newer than anything before.
        let mut s = SourceSeq::default();
        for q in 0..14 {
            s.push(q, u64::from(q) * 100);
        }
        for q in 1..6 {
            s.push(q, 10_000 + u64::from(q) * 100);
        }
        s.close();
        assert_eq!((s.incarnations, s.duplicates), (2, 0));
        // The missing frame 0 is before the incarnation's first: not counted as a gap.
        assert_eq!(s.missing, 0);
    }

    #[test]
    fn an_unrecorded_sample_counts_once_however_often_it_is_answered() {
        let cmd = |answers: u32, mode| CommandAt {
            mono_ns: 0,
            answers,
            mode,
        };
        let r = Recording {
            sensor_seqs: [0, 1, 3].into_iter().collect(),
            // Sample 2 (lost by the recorder) answered by a command and by telemetry; sample 4
            // by telemetry only; a SafeStop does not use the law.
            commands: vec![
                cmd(0, CommandMode::Run),
                cmd(2, CommandMode::Run),
                cmd(5, CommandMode::SafeStop),
            ],
            telemetry_answers: vec![0, 2, 4],
            ..Recording::default()
        };
        assert_eq!(r.answers_to_unrecorded(), 2);
    }

    #[test]
    fn longest_gap_and_time_to_safe_inside_it() {
        let cmd = |t: u64| CommandAt {
            mono_ns: t * 1_000_000,
            answers: 0,
            mode: CommandMode::Run,
        };
        let mut r = Recording {
            commands: vec![cmd(0), cmd(1), cmd(2), cmd(202), cmd(203)],
            ..Recording::default()
        };
        assert_eq!(r.longest_command_gap(), Some((2_000_000, 202_000_000)));
        let st = |t: u64, state| StatusAt {
            mono_ns: t * 1_000_000,
            status: NodeStatus {
                state,
                ..NodeStatus::default()
            },
        };
        r.statuses.insert(
            "bridge".into(),
            vec![st(1, NodeState::Running), st(23, NodeState::Degraded)],
        );
        let ms = r.time_to_safe_ms("bridge", 2_000_000).unwrap();
        assert!((ms - 21.0).abs() < 1e-9, "{ms}");
        assert_eq!(r.time_to_safe_ms("plant", 0), None);
    }

    #[test]
    fn signal_names() {
        assert_eq!(signal_of("sbw/r1/sensor"), "sensor");
        assert_eq!(signal_of("sbw/r1/status/plant"), "status/plant");
    }

    #[test]
    fn this_process_is_alive_and_has_no_children() {
        assert!(alive(std::process::id()));
        assert!(children_of(std::process::id()).is_empty());
        let me = cmdline(std::process::id());
        assert!(!me.is_empty() && !me.ends_with(' '), "{me:?}");
        assert!(!alive(u32::MAX));
    }
}
