//! Receiver-side end-to-end checks in the spirit of AUTOSAR E2E profile 4 (counter, data id,
//! CRC), extended with a schema version and a staleness bound.
//!
//! Order of the checks (the first that fails decides):
//! 1. length and CRC-32/AUTOSAR → CORRUPT;
//! 2. schema version → WRONG_VERSION;
//! 3. data id of the topic → CORRUPT (a misrouted or masquerading frame);
//! 4. body decodes (postcard, no trailing bytes, finite values) → CORRUPT;
//! 5. sequence counter against the last accepted one of the same source:
//!    Δ = 0 → REPEATED; 1 ≤ Δ ≤ `max_delta_counter` → OK (Δ−1 counted as lost);
//!    otherwise → WRONG_SEQUENCE;
//! 6. age `now − mono_time_ns` > `max_age_ns` → STALE.
//!
//! Before the sequence check, a checker pinned to its peers ([`SourcePin`]) classifies an
//! intact frame of any other source as FOREIGN: a second publisher on a control-path topic, or
//! one masquerading as a peer with a valid header, CRC and data id, never reaches a law. Such a
//! frame touches no per-source state.
//!
//! Deviations from profile 4, chosen for a control loop and documented in WIRE.md:
//! - A counter that goes *backwards* (Δ ≥ 2³¹ in wrapping arithmetic: a reordered or replayed
//!   frame) is WRONG_SEQUENCE and does **not** move the state, so a late duplicate can never be
//!   accepted afterwards.
//! - A restarted publisher (counter back at 0) is recognised by its `mono_time_ns`: a frame whose
//!   counter did not advance (Δ = 0 or backwards) but whose monotonic time is *later* than that of
//!   the last accepted frame of the source cannot be a duplicate or a reordered frame (those carry
//!   the same or an older time), so it is OK and restarts the state. Where that clue is missing
//!   (publishers that send 0, a rebooted machine), `resync_after` consecutive frames counting up
//!   by one re-adopt the stream; the last of them is OK.
//! - Conversely a frame whose counter advances but whose `mono_time_ns` is *earlier* than that
//!   of the last accepted frame is a late frame of an earlier incarnation (iceoryx2 keeps one
//!   queue per publisher, so a dead publisher's samples can surface after its successor's):
//!   WRONG_SEQUENCE, state unchanged (with the same `resync_after` escape).
//! - A *forward* jump larger than `max_delta_counter` is WRONG_SEQUENCE and moves the state
//!   forward (as profile 4 does), so the next frame is OK again.
//! - STALE frames are in order: they move the state, they are just too old to use.

use crate::frame::{DecodeError, HEADER_LEN, Header, check_frame, decode_body};
use crate::messages::{E2eCounters, Message};
use crate::topic::Signal;

/// Classification of one received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum E2eStatus {
    /// Intact, in order, fresh: may be used.
    Ok,
    /// Same counter as the last accepted frame of this source.
    Repeated,
    /// Counter went backwards or jumped too far forward.
    WrongSequence,
    /// Length, CRC, data id or body check failed.
    Corrupt,
    /// Intact and in order but older than the configured bound.
    Stale,
    /// Intact but of another schema version.
    WrongVersion,
    /// Intact, but from a source the receiver is not pinned to.
    Foreign,
}

impl E2eStatus {
    /// The upper-case name used in logs and reports (`OK`, `WRONG_SEQUENCE`, ...).
    pub const fn as_str(self) -> &'static str {
        match self {
            E2eStatus::Ok => "OK",
            E2eStatus::Repeated => "REPEATED",
            E2eStatus::WrongSequence => "WRONG_SEQUENCE",
            E2eStatus::Corrupt => "CORRUPT",
            E2eStatus::Stale => "STALE",
            E2eStatus::WrongVersion => "WRONG_VERSION",
            E2eStatus::Foreign => "FOREIGN",
        }
    }
}

impl core::fmt::Display for E2eStatus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl From<&DecodeError> for E2eStatus {
    fn from(e: &DecodeError) -> Self {
        match e {
            DecodeError::WrongVersion { .. } => E2eStatus::WrongVersion,
            _ => E2eStatus::Corrupt,
        }
    }
}

/// Limits of the checker.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "std", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "std", serde(default, deny_unknown_fields))]
pub struct E2eConfig {
    /// Largest accepted counter step (profile 4 "MaxDeltaCounter"); Δ−1 frames count as lost.
    /// Default 1000: 0.1 s of loss at 10 kHz.
    pub max_delta_counter: u32,
    /// Consecutive frames (+1 each) after which a counter that went backwards is adopted as a
    /// restarted publisher. Default 3.
    pub resync_after: u32,
    /// Frames older than this (receiver's monotonic clock minus `mono_time_ns`) are STALE.
    /// `None` (default) disables the check: only meaningful when publisher and receiver share
    /// a monotonic clock (same machine).
    pub max_age_ns: Option<u64>,
}

impl Default for E2eConfig {
    fn default() -> Self {
        E2eConfig {
            max_delta_counter: 1000,
            resync_after: 3,
            max_age_ns: None,
        }
    }
}

/// A rejected [`E2eConfig`] field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum E2eConfigError {
    /// `max_delta_counter` must be in 1..2³¹.
    #[error("e2e.max_delta_counter = {0}: must be in 1..=2147483647")]
    MaxDeltaCounter(u32),
    /// `resync_after` must be at least 1.
    #[error("e2e.resync_after = {0}: must be at least 1")]
    ResyncAfter(u32),
    /// `max_age_ns` must be positive.
    #[error("e2e.max_age_ns = 0: must be positive (omit it to disable)")]
    MaxAge,
}

impl E2eConfig {
    /// Rejects values that would make the checker meaningless.
    pub fn validate(&self) -> Result<(), E2eConfigError> {
        if self.max_delta_counter == 0 || self.max_delta_counter >= 1 << 31 {
            return Err(E2eConfigError::MaxDeltaCounter(self.max_delta_counter));
        }
        if self.resync_after == 0 {
            return Err(E2eConfigError::ResyncAfter(self.resync_after));
        }
        if self.max_age_ns == Some(0) {
            return Err(E2eConfigError::MaxAge);
        }
        Ok(())
    }
}

/// Most sources a [`SourcePin`] lists.
pub const MAX_PINNED: usize = 8;

/// A pin list longer than [`MAX_PINNED`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{len} pinned sources: at most {MAX_PINNED}")]
pub struct PinError {
    /// How many were given.
    pub len: usize,
}

/// Which sources a checker admits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SourcePin {
    ids: [u32; MAX_PINNED],
    len: u8,
    lock_first: bool,
}

impl SourcePin {
    /// Every source (no pinning).
    pub const ANY: SourcePin = SourcePin {
        ids: [0; MAX_PINNED],
        len: 0,
        lock_first: false,
    };

    /// Exactly these sources (at most [`MAX_PINNED`]; an empty list admits none).
    pub fn only(ids: &[u32]) -> Result<SourcePin, PinError> {
        if ids.len() > MAX_PINNED {
            return Err(PinError { len: ids.len() });
        }
        let mut pin = SourcePin::ANY;
        pin.ids[..ids.len()].copy_from_slice(ids);
        pin.len = ids.len() as u8;
        pin.lock_first = false;
        Ok(pin)
    }

    /// The source of the first intact frame, then only that one.
    pub const fn first() -> SourcePin {
        SourcePin {
            ids: [0; MAX_PINNED],
            len: 0,
            lock_first: true,
        }
    }

    /// Whether this pin admits every source.
    pub fn is_any(&self) -> bool {
        self.len == 0 && !self.lock_first
    }

    /// The sources admitted so far (empty: any, or not locked yet).
    pub fn sources(&self) -> &[u32] {
        &self.ids[..usize::from(self.len)]
    }

    /// Whether a frame of `source` is admitted (locking onto it when waiting for the first).
    fn admits(&mut self, source: u32) -> bool {
        if self.lock_first && self.len == 0 {
            self.ids[0] = source;
            self.len = 1;
            return true;
        }
        self.is_any() || self.sources().contains(&source)
    }
}

/// Sources tracked per checker; a further source evicts the one heard from least recently
/// (whose next frame is then accepted as a first frame).
pub const MAX_SOURCES: usize = 8;

#[derive(Debug, Clone, Copy, Default)]
struct SourceState {
    in_use: bool,
    source: u32,
    last: u32,
    /// `mono_time_ns` of the frame that last moved the state.
    last_mono: u64,
    /// Backward chain: last counter seen and its length.
    chain_last: u32,
    chain_len: u32,
    last_seen: u64,
}

impl SourceState {
    /// A frame that neither advances the counter nor is newer in time: rejected, unless it
    /// completes a chain of `resync_after` frames counting up by one (a restarted stream
    /// without a usable time), which is adopted.
    fn backward(
        &mut self,
        seq: u32,
        mono: u64,
        resync_after: u32,
        reject: E2eStatus,
    ) -> (E2eStatus, u32) {
        if self.chain_len > 0 && seq == self.chain_last.wrapping_add(1) {
            self.chain_len += 1;
        } else {
            self.chain_len = 1;
        }
        self.chain_last = seq;
        if self.chain_len >= resync_after {
            self.last = seq;
            self.last_mono = mono;
            self.chain_len = 0;
            (E2eStatus::Ok, 0)
        } else {
            (reject, 0)
        }
    }
}

/// The verdict on one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked<T> {
    /// Classification.
    pub status: E2eStatus,
    /// Frames lost just before this one (counter gap), for OK frames.
    pub lost: u32,
    /// The header, when the frame was intact (all but CORRUPT by length/CRC).
    pub header: Option<Header>,
    /// The message, when it decoded (OK, REPEATED, WRONG_SEQUENCE, STALE).
    pub message: Option<T>,
}

impl<T> Checked<T> {
    /// The message if and only if the status is OK.
    pub fn ok(self) -> Option<(Header, T)> {
        match (self.status, self.header, self.message) {
            (E2eStatus::Ok, Some(h), Some(m)) => Some((h, m)),
            _ => None,
        }
    }
}

/// Stateful checker for one topic: tracks the counter of each source (up to [`MAX_SOURCES`])
/// and counts every classification. No allocation.
#[derive(Debug, Clone)]
pub struct E2eChecker {
    signal: Signal,
    config: E2eConfig,
    pin: SourcePin,
    sources: [SourceState; MAX_SOURCES],
    tick: u64,
    counters: E2eCounters,
}

impl E2eChecker {
    /// A checker for topics of `signal`. `config` should have passed [`E2eConfig::validate`];
    /// out-of-range values are clamped into range.
    pub fn new(signal: Signal, config: E2eConfig) -> E2eChecker {
        let config = E2eConfig {
            max_delta_counter: config.max_delta_counter.clamp(1, (1 << 31) - 1),
            resync_after: config.resync_after.max(1),
            max_age_ns: config.max_age_ns,
        };
        E2eChecker {
            signal,
            config,
            pin: SourcePin::ANY,
            sources: [SourceState::default(); MAX_SOURCES],
            tick: 0,
            counters: E2eCounters::default(),
        }
    }

    /// The signal checked.
    pub fn signal(&self) -> Signal {
        self.signal
    }

    /// Counts so far.
    pub fn counters(&self) -> &E2eCounters {
        &self.counters
    }

    /// Admits frames of the sources of `pin` only; the others are FOREIGN.
    pub fn pin(&mut self, pin: SourcePin) {
        self.pin = pin;
    }

    /// The sources admitted.
    pub fn pinned(&self) -> &SourcePin {
        &self.pin
    }

    /// Forgets every source (counts are kept).
    pub fn reset_sources(&mut self) {
        self.sources = [SourceState::default(); MAX_SOURCES];
    }

    /// Checks and decodes one frame of message type `M`. `now_mono_ns` is the receiver's
    /// CLOCK_MONOTONIC (only used when `max_age_ns` is set).
    pub fn check<M: Message>(&mut self, bytes: &[u8], now_mono_ns: u64) -> Checked<M> {
        debug_assert_eq!(M::SIGNAL, self.signal);
        let (header, body) = match check_frame(bytes, self.signal) {
            Ok(v) => v,
            Err(e) => return self.reject(&e, bytes),
        };
        if !self.pin.admits(header.source) {
            return self.foreign(header);
        }
        let message = match decode_body::<M>(body) {
            Ok(m) => m,
            Err(e) => return self.reject(&e, bytes),
        };
        let (status, lost) = self.sequence_and_age(&header, now_mono_ns);
        Checked {
            status,
            lost,
            header: Some(header),
            message: Some(message),
        }
    }

    /// Checks a frame without decoding its body (for recorders and bridges of raw bytes):
    /// steps 1–3, 5 and 6.
    pub fn check_raw(&mut self, bytes: &[u8], now_mono_ns: u64) -> Checked<()> {
        let header = match check_frame(bytes, self.signal) {
            Ok((h, _)) => h,
            Err(e) => return self.reject(&e, bytes),
        };
        if !self.pin.admits(header.source) {
            return self.foreign(header);
        }
        let (status, lost) = self.sequence_and_age(&header, now_mono_ns);
        Checked {
            status,
            lost,
            header: Some(header),
            message: Some(()),
        }
    }

    fn foreign<T>(&mut self, header: Header) -> Checked<T> {
        self.count(E2eStatus::Foreign, 0);
        Checked {
            status: E2eStatus::Foreign,
            lost: 0,
            header: Some(header),
            message: None,
        }
    }

    fn reject<T>(&mut self, e: &DecodeError, bytes: &[u8]) -> Checked<T> {
        let status = E2eStatus::from(e);
        self.count(status, 0);
        // Keep the header when the frame was intact but of another version / topic / body.
        let header = match e {
            DecodeError::WrongVersion { .. }
            | DecodeError::WrongDataId { .. }
            | DecodeError::Body(_)
            | DecodeError::Invalid(_) => bytes.first_chunk::<HEADER_LEN>().map(Header::read),
            _ => None,
        };
        Checked {
            status,
            lost: 0,
            header,
            message: None,
        }
    }

    fn count(&mut self, status: E2eStatus, lost: u32) {
        let c = &mut self.counters;
        let slot = match status {
            E2eStatus::Ok => &mut c.ok,
            E2eStatus::Repeated => &mut c.repeated,
            E2eStatus::WrongSequence => &mut c.wrong_sequence,
            E2eStatus::Corrupt => &mut c.corrupt,
            E2eStatus::Stale => &mut c.stale,
            E2eStatus::WrongVersion => &mut c.wrong_version,
            E2eStatus::Foreign => &mut c.foreign,
        };
        *slot = slot.saturating_add(1);
        c.lost = c.lost.saturating_add(u64::from(lost));
    }

    fn slot_of(&mut self, source: u32) -> (&mut SourceState, bool) {
        let idx = self
            .sources
            .iter()
            .position(|s| s.in_use && s.source == source);
        match idx {
            Some(i) => (&mut self.sources[i], true),
            None => {
                // Free slot, else the least recently seen one.
                let mut victim = 0;
                for (i, s) in self.sources.iter().enumerate() {
                    if !s.in_use {
                        victim = i;
                        break;
                    }
                    if s.last_seen < self.sources[victim].last_seen {
                        victim = i;
                    }
                }
                (&mut self.sources[victim], false)
            }
        }
    }

    fn sequence_and_age(&mut self, header: &Header, now_mono_ns: u64) -> (E2eStatus, u32) {
        self.tick += 1;
        let tick = self.tick;
        let config = self.config;
        let seq = header.sequence;
        let (state, known) = self.slot_of(header.source);
        let (mut status, lost) = if !known {
            *state = SourceState {
                in_use: true,
                source: header.source,
                last: seq,
                last_mono: header.mono_time_ns,
                chain_last: 0,
                chain_len: 0,
                last_seen: tick,
            };
            (E2eStatus::Ok, 0)
        } else {
            state.last_seen = tick;
            let delta = seq.wrapping_sub(state.last);
            let forward = delta != 0 && delta < 1 << 31;
            let older = header.mono_time_ns < state.last_mono;
            if !forward && header.mono_time_ns > state.last_mono {
                // Not advanced, yet newer than anything accepted: a restarted publisher.
                state.last = seq;
                state.last_mono = header.mono_time_ns;
                state.chain_len = 0;
                (E2eStatus::Ok, 0)
            } else if delta == 0 && older {
                // Same counter from the past: part of a possible restarted stream.
                state.backward(
                    seq,
                    header.mono_time_ns,
                    config.resync_after,
                    E2eStatus::Repeated,
                )
            } else if delta == 0 {
                (E2eStatus::Repeated, 0)
            } else if forward && older {
                // Ahead in counter but from the past: a late frame of an earlier incarnation.
                state.backward(
                    seq,
                    header.mono_time_ns,
                    config.resync_after,
                    E2eStatus::WrongSequence,
                )
            } else if delta <= config.max_delta_counter {
                state.last = seq;
                state.last_mono = header.mono_time_ns;
                state.chain_len = 0;
                (E2eStatus::Ok, delta - 1)
            } else if forward {
                // Forward jump beyond the bound: reject, then follow (profile 4).
                state.last = seq;
                state.last_mono = header.mono_time_ns;
                state.chain_len = 0;
                (E2eStatus::WrongSequence, 0)
            } else {
                // Backwards: reject; adopt only a consistent new stream (restart).
                state.backward(
                    seq,
                    header.mono_time_ns,
                    config.resync_after,
                    E2eStatus::WrongSequence,
                )
            }
        };
        if status == E2eStatus::Ok
            && let Some(max_age) = config.max_age_ns
            && now_mono_ns.saturating_sub(header.mono_time_ns) > max_age
        {
            status = E2eStatus::Stale;
        }
        let lost = if status == E2eStatus::Ok { lost } else { 0 };
        self.count(status, lost);
        (status, lost)
    }
}
