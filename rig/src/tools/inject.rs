//! `rig inject`: a man-in-the-middle gateway that puts the EN 50159 threats into one protected
//! stream on a real bus.
//!
//! On a CAN bus every node hears every frame, so a third node can add frames (repetition,
//! insertion, masquerade) but cannot take one away or reorder two. A fault-injection gateway can:
//! the stream's sender sits on the upstream bus (the plant emulator on `vcan1`), the receiver on
//! the downstream bus (the daemon on `vcan0`); the gateway forwards every frame both ways and, at
//! the planned positions of the target message, applies a threat instead. This is how HIL
//! fault-injection boxes are wired, and it needs no kernel gateway module (`can-gw`).
//!
//! Positions count the target message's frames from upstream, from 0. What each threat sends in
//! place of frame `k` (and what an EN 50159 receiver must conclude, see [`Threat::expected`]):
//!
//! | threat | downstream sees |
//! |---|---|
//! | repetition | `k`, then `k` again |
//! | deletion | nothing for `k` |
//! | insertion | `k`, then a forged frame with the next counter and a CRC made without the data ID |
//! | resequencing | `k+1`, then `k` |
//! | corruption | `k` with one payload bit flipped |
//! | delay | `k` and everything after it held back for `--delay-ms` |
//! | masquerade | `k`'s payload protected by another message's sender (its data ID) |
//!
//! A planned position is the earliest frame a threat may hit. With a gate
//! ([`Injector::waiting_for_active`], `--wait-active N`), a threat waits past it until the
//! receiver has said Active in its last N `RigStatus` frames (seen on the way back), so that a
//! test meets the state it tests however fast the machine ran; a threat that waits longer than
//! [`MAX_WAIT_FRAMES`] frames fails the run with that reason.

use std::collections::VecDeque;
use std::fmt;
use std::time::Duration;

use dbc::codec::E2eLayout;
use dbc::codec::MessageSpec;
use dbc::e2e::{crc8_j1850, frame_crc, protect};
use dbc::{Bus, BusError, CanFrame, TypedMessage};

/// One of the seven EN 50159 threats to messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Threat {
    /// A frame arrives twice.
    Repetition,
    /// A frame never arrives.
    Deletion,
    /// A frame nobody authorised is added.
    Insertion,
    /// Two frames arrive in the wrong order.
    Resequencing,
    /// A frame's bits change on the way.
    Corruption,
    /// A frame arrives late.
    Delay,
    /// A frame from another sender poses as this stream's.
    Masquerade,
}

impl Threat {
    /// Every threat, in EN 50159's order.
    pub const ALL: [Threat; 7] = [
        Self::Repetition,
        Self::Deletion,
        Self::Insertion,
        Self::Resequencing,
        Self::Corruption,
        Self::Delay,
        Self::Masquerade,
    ];

    /// The name used on the command line and in logs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Repetition => "repetition",
            Self::Deletion => "deletion",
            Self::Insertion => "insertion",
            Self::Resequencing => "resequencing",
            Self::Corruption => "corruption",
            Self::Delay => "delay",
            Self::Masquerade => "masquerade",
        }
    }

    /// What the E2E receiver concludes (for the threat's extra or altered frame).
    pub fn expected(self) -> &'static str {
        match self {
            Self::Repetition => "Repeated",
            Self::Deletion => "Lost (counter skipped)",
            Self::Insertion | Self::Corruption | Self::Masquerade => "CrcMismatch",
            Self::Resequencing => "OutOfOrder",
            Self::Delay => "Late (after a sensor timeout)",
        }
    }

    /// Parses a name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == s)
    }
}

impl fmt::Display for Threat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One planned injection: `threat` on `count` consecutive target frames from frame `at`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The threat.
    pub threat: Threat,
    /// First target frame it applies to (0-based).
    pub at: u64,
    /// How many consecutive target frames.
    pub count: u32,
}

/// Largest count of one plan step (frames in a row).
pub const MAX_PLAN_COUNT: u32 = 1_000_000;
/// Largest frame number a plan step may start at (a 1 kHz message for 30 years: the sums of
/// frame numbers and counts cannot overflow).
pub const MAX_PLAN_FRAME: u64 = 1 << 40;

/// Parses a plan: comma-separated `THREAT[*COUNT]@FRAME`, e.g. `repetition@1500,corruption*5@4000`.
/// Steps may come in any order but must not overlap.
pub fn parse_plan(s: &str) -> anyhow::Result<Vec<Step>> {
    let mut steps = Vec::new();
    for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
        let (what, at) =
            item.split_once('@').ok_or_else(|| anyhow::anyhow!("{item}: expected THREAT[*COUNT]@FRAME"))?;
        let (name, count) = match what.split_once('*') {
            Some((n, c)) => (n, c.parse().map_err(|_| anyhow::anyhow!("{item}: bad count {c}"))?),
            None => (what, 1),
        };
        let threat = Threat::parse(name).ok_or_else(|| {
            let names: Vec<_> = Threat::ALL.iter().map(|t| t.name()).collect();
            anyhow::anyhow!("{item}: unknown threat {name} (one of {})", names.join(", "))
        })?;
        anyhow::ensure!((1..=MAX_PLAN_COUNT).contains(&count), "{item}: count must be in [1, {MAX_PLAN_COUNT}]");
        let at: u64 = at.parse().map_err(|_| anyhow::anyhow!("{item}: bad frame number {at}"))?;
        anyhow::ensure!(at <= MAX_PLAN_FRAME, "{item}: frame number must be at most {MAX_PLAN_FRAME}");
        steps.push(Step { threat, at, count });
    }
    anyhow::ensure!(!steps.is_empty(), "the plan is empty");
    steps.sort_by_key(|s| s.at);
    for w in steps.windows(2) {
        // A resequencing step also takes the frame after its last one.
        let extra = u64::from(w[0].threat == Threat::Resequencing);
        anyhow::ensure!(
            w[0].at + u64::from(w[0].count) + extra <= w[1].at,
            "steps {}@{} and {}@{} overlap",
            w[0].threat,
            w[0].at,
            w[1].threat,
            w[1].at
        );
    }
    Ok(steps)
}

/// What the gateway sends downstream, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Emit {
    /// Send this frame.
    Frame(CanFrame),
    /// Hold everything after this point back for so long.
    Hold(Duration),
}

/// A threat applied to one target frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Injection {
    /// The threat.
    pub threat: Threat,
    /// The target frame's number (0-based, counted upstream).
    pub frame: u64,
    /// The frame as the sender sent it.
    pub original: CanFrame,
}

/// The threat logic, free of I/O: frames in, frames out.
#[derive(Debug, Clone)]
pub struct Injector {
    target: &'static MessageSpec,
    layout: E2eLayout,
    other: (&'static MessageSpec, E2eLayout),
    steps: Vec<Step>,
    next: usize,
    /// The frame the current step began at (later than its plan when it waited for the gate).
    began: Option<u64>,
    seen: u64,
    held: Option<CanFrame>,
    delay: Duration,
    /// Consecutive Active `RigStatus` frames a step waits for (0: no gate).
    gate: u32,
    /// Consecutive Active `RigStatus` frames seen so far.
    active_run: u32,
    /// Why the plan cannot go on (a step waited too long for its gate).
    gave_up: Option<String>,
}

/// Target frames a gated step waits at most past its planned position: 30 s at 1 kHz.
pub const MAX_WAIT_FRAMES: u64 = 30_000;

impl Injector {
    /// An injector for `target` (an E2E-protected message) following `steps`; `delay` is how long
    /// the delay threat holds frames back (longer than the receiver's timeout to be detected).
    pub fn new(target: &'static MessageSpec, steps: Vec<Step>, delay: Duration) -> anyhow::Result<Self> {
        let layout = target.e2e.ok_or_else(|| anyhow::anyhow!("{} has no E2E header to attack", target.name))?;
        // The masquerader: another protected message of the same length (its sender's data ID).
        let other = dbc::MESSAGES
            .iter()
            .filter(|m| m.id != target.id && m.len == target.len)
            .find_map(|m| m.e2e.map(|l| (m, l)))
            .ok_or_else(|| anyhow::anyhow!("no other protected {}-byte message to masquerade with", target.len))?;
        let mut steps = steps;
        steps.sort_by_key(|s| s.at);
        Ok(Self {
            target,
            layout,
            other,
            steps,
            next: 0,
            began: None,
            seen: 0,
            held: None,
            delay,
            gate: 0,
            active_run: 0,
            gave_up: None,
        })
    }

    /// Each step waits, past its planned frame, until the receiver's last `statuses` `RigStatus`
    /// frames all said Active (10 Hz: `statuses` × 100 ms).
    pub fn waiting_for_active(mut self, statuses: u32) -> Self {
        self.gate = statuses;
        self
    }

    /// A frame from downstream (the receiver's side): its `RigStatus` opens or closes the gate.
    pub fn observe_downstream(&mut self, f: &CanFrame) {
        if f.id() != dbc::RigStatus::ID {
            return;
        }
        match dbc::RigStatus::decode(f) {
            Ok(st) if st.rig_mode == dbc::RigMode::Active => self.active_run = self.active_run.saturating_add(1),
            _ => self.active_run = 0,
        }
    }

    /// Why the plan was abandoned, if it was: a step's gate stayed shut too long.
    pub fn gave_up(&self) -> Option<&str> {
        self.gave_up.as_deref()
    }

    /// The message under attack.
    pub fn target(&self) -> &'static MessageSpec {
        self.target
    }

    /// True once every step was applied (and no frame is held).
    pub fn done(&self) -> bool {
        self.next >= self.steps.len() && self.held.is_none()
    }

    /// Whether the gate lets a step begin.
    fn open(&self) -> bool {
        self.active_run >= self.gate
    }

    /// One frame from upstream: appends what to send downstream to `out`, and returns the
    /// injection if a threat was applied to it.
    pub fn feed(&mut self, f: &CanFrame, out: &mut Vec<Emit>) -> Option<Injection> {
        if f.id() != self.target.id {
            out.push(Emit::Frame(*f));
            return None;
        }
        let n = self.seen;
        self.seen += 1;
        if let Some(older) = self.held.take() {
            // Resequencing: the newer frame overtakes the held one.
            out.push(Emit::Frame(*f));
            out.push(Emit::Frame(older));
            return None;
        }
        // The current step ends `count` frames after it began; the next waits for its planned
        // frame and, gated, for the receiver to be Active.
        while let (Some(s), Some(b)) = (self.steps.get(self.next), self.began) {
            if n < b + u64::from(s.count) {
                break;
            }
            self.next += 1;
            self.began = None;
        }
        let Some(step) = self.steps.get(self.next).copied().filter(|s| n >= s.at) else {
            out.push(Emit::Frame(*f));
            return None;
        };
        if self.began.is_none() {
            if !self.open() || self.gave_up.is_some() {
                if self.gave_up.is_none() && n - step.at >= MAX_WAIT_FRAMES {
                    self.gave_up = Some(format!(
                        "{}@{}: the receiver was not Active in {} RigStatus frames in a row within {MAX_WAIT_FRAMES} {} frames after frame {}",
                        step.threat, step.at, self.gate, self.target.name, step.at
                    ));
                }
                out.push(Emit::Frame(*f));
                return None;
            }
            self.began = Some(n);
        }
        match step.threat {
            Threat::Repetition => out.extend([Emit::Frame(*f), Emit::Frame(*f)]),
            Threat::Deletion => {}
            Threat::Insertion => out.extend([Emit::Frame(*f), Emit::Frame(self.forged_next(f))]),
            Threat::Resequencing => self.held = Some(*f),
            Threat::Corruption => {
                let mut g = *f;
                // A payload bit (byte 3 carries a signal): a CRC-8 detects every single-bit error.
                if let Some(b) = g.data_mut().get_mut(3) {
                    *b ^= 0x10;
                }
                out.push(Emit::Frame(g));
            }
            Threat::Delay => out.extend([Emit::Hold(self.delay), Emit::Frame(*f)]),
            Threat::Masquerade => {
                let mut g = *f;
                let (spec, layout) = self.other;
                protect(spec, layout, &mut g, self.counter(f));
                out.push(Emit::Frame(g));
            }
        }
        Some(Injection { threat: step.threat, frame: n, original: *f })
    }

    fn counter(&self, f: &CanFrame) -> u8 {
        (dbc::codec::get_raw(&self.target.signals[self.layout.counter_signal], f.padded()) & 0xF) as u8
    }

    /// An inserted frame as an outsider would build it: the next counter, a changed value, and a
    /// CRC over the payload alone (the outsider does not know the data ID). Should that CRC match
    /// by chance (1 in 256), it is made wrong, so that runs are reproducible.
    fn forged_next(&self, f: &CanFrame) -> CanFrame {
        let mut g = *f;
        let mut data = *g.padded();
        let _ = dbc::codec::set_raw(
            &self.target.signals[self.layout.counter_signal],
            &mut data,
            i64::from((self.counter(f) + 1) & 0xF),
        );
        if let Some(x) = CanFrame::from_padded(f.id(), f.len() as u8, data) {
            g = x;
        }
        if let Some(b) = g.data_mut().get_mut(2) {
            *b ^= 0x40;
        }
        let mut crc = crc8_j1850(g.data().get(1..).unwrap_or(&[]));
        if crc == frame_crc(self.layout.data_id, &g) {
            crc ^= 0x01;
        }
        if let Some(b) = g.data_mut().first_mut() {
            *b = crc;
        }
        g
    }
}

/// Counts over a gateway run.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    /// Frames received from upstream.
    pub upstream_frames: u64,
    /// Frames sent downstream (including injected ones).
    pub downstream_sent: u64,
    /// Frames forwarded from downstream back upstream.
    pub returned: u64,
    /// Threats applied.
    pub injections: u64,
    /// Sends refused by either bus.
    pub send_errors: u64,
    /// Frames the receive paths lost, or receive errors.
    pub rx_lost: u64,
    /// Why the plan was abandoned ([`Injector::gave_up`]).
    pub gave_up: Option<String>,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} frames from upstream, {} sent downstream, {} returned upstream; {} threats applied; {} send errors, {} lost on receive",
            self.upstream_frames, self.downstream_sent, self.returned, self.injections, self.send_errors, self.rx_lost
        )
    }
}

/// Runs the gateway until `stop` resolves. `on_injection` is called with each applied threat and
/// the `CLOCK_MONOTONIC` time it was applied (for logs that are compared with the receiver's).
pub async fn run<U: Bus, D: Bus>(
    inj: &mut Injector,
    up: &mut U,
    down: &mut D,
    stop: impl Future<Output = ()>,
    mut on_injection: impl FnMut(&Injection, u64),
) -> Summary {
    tokio::pin!(stop);
    let mut s = Summary::default();
    let mut queue: VecDeque<Emit> = VecDeque::with_capacity(64);
    let mut out = Vec::with_capacity(4);
    let mut hold_until: Option<tokio::time::Instant> = None;
    loop {
        // Send what is due, in order; a Hold stops the queue until its time.
        while hold_until.is_none_or(|t| tokio::time::Instant::now() >= t) {
            hold_until = None;
            match queue.pop_front() {
                Some(Emit::Frame(f)) => match down.send(&f).await {
                    Ok(()) => s.downstream_sent += 1,
                    Err(_) => s.send_errors += 1,
                },
                Some(Emit::Hold(d)) => hold_until = Some(tokio::time::Instant::now() + d),
                None => break,
            }
        }
        let release = async {
            match hold_until {
                Some(t) => tokio::time::sleep_until(t).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            biased;
            () = &mut stop => break,
            () = release => {}
            r = up.recv() => match r {
                Ok(tf) => {
                    s.upstream_frames += 1;
                    out.clear();
                    if let Some(i) = inj.feed(&tf.frame, &mut out) {
                        s.injections += 1;
                        on_injection(&i, dbc::monotonic_ns());
                    }
                    queue.extend(out.iter().copied());
                    // The gateway goes on forwarding (the loop must not stall), but the plan
                    // is over: the caller reports why.
                    if inj.gave_up().is_some() && s.gave_up.is_none() {
                        s.gave_up = inj.gave_up().map(str::to_string);
                    }
                }
                Err(e) => rx_error(&mut s, e).await,
            },
            r = down.recv() => match r {
                Ok(tf) => {
                    inj.observe_downstream(&tf.frame);
                    match up.send(&tf.frame).await {
                        Ok(()) => s.returned += 1,
                        Err(_) => s.send_errors += 1,
                    }
                }
                Err(e) => rx_error(&mut s, e).await,
            },
        }
    }
    s
}

async fn rx_error(s: &mut Summary, e: BusError) {
    match e {
        BusError::RxOverflow { dropped, .. } => s.rx_lost += dropped,
        _ => {
            // An interface that went down: count it and try again shortly, like a real gateway.
            s.rx_lost += 1;
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dbc::{E2eRx, E2eStatus, E2eTx, SensorFront, SensorRear, TimedFrame, TypedMessage};

    fn stream(n: usize) -> Vec<CanFrame> {
        let mut tx = E2eTx::for_message::<SensorFront>();
        (0..n)
            .map(|k| tx.encode(&SensorFront { body_accel_front_mps2: 0.01 * k as f64, ..Default::default() }).unwrap())
            .collect()
    }

    /// Feeds 12 frames at 1 ms through a one-step plan at frame 5 and returns the receiver's
    /// verdicts in arrival order (a Hold shifts the clock).
    fn verdicts(threat: Threat, count: u32) -> Vec<E2eStatus> {
        let steps = vec![Step { threat, at: 5, count }];
        let mut inj = Injector::new(SensorFront::spec(), steps, Duration::from_millis(50)).unwrap();
        let mut rx = E2eRx::new(SensorFront::spec(), 10_000_000).unwrap();
        let (mut t, mut got, mut out) = (0u64, Vec::new(), Vec::new());
        for f in stream(12) {
            t += 1_000_000;
            out.clear();
            inj.feed(&f, &mut out);
            for e in &out {
                match e {
                    Emit::Hold(d) => t += d.as_nanos() as u64,
                    Emit::Frame(g) => got.push(rx.check(&TimedFrame { t_ns: t, frame: *g })),
                }
            }
        }
        assert!(inj.done());
        got
    }

    #[test]
    fn each_threat_is_classified_as_en50159_expects() {
        use E2eStatus::*;
        let ok = |n| vec![Ok; n];
        let cases: [(Threat, Vec<E2eStatus>); 7] = [
            (Threat::Repetition, [ok(6), vec![Repeated], ok(6)].concat()),
            (Threat::Deletion, [ok(5), vec![Lost { missing: 1 }], ok(5)].concat()),
            (Threat::Insertion, [ok(6), vec![CrcMismatch], ok(6)].concat()),
            (Threat::Resequencing, [ok(5), vec![Lost { missing: 1 }, OutOfOrder], ok(5)].concat()),
            (Threat::Corruption, [ok(5), vec![CrcMismatch, Lost { missing: 1 }], ok(5)].concat()),
            (Threat::Delay, [ok(5), vec![Late { gap_ns: 51_000_000 }], ok(6)].concat()),
            (Threat::Masquerade, [ok(5), vec![CrcMismatch, Lost { missing: 1 }], ok(5)].concat()),
        ];
        for (threat, want) in cases {
            assert_eq!(verdicts(threat, 1), want, "{threat}");
        }
    }

    #[test]
    fn a_burst_hits_consecutive_frames() {
        let v = verdicts(Threat::Corruption, 4);
        assert_eq!(v.iter().filter(|s| **s == E2eStatus::CrcMismatch).count(), 4, "{v:?}");
        // The refused frames are missing from the sequence: the next intact one says so.
        assert_eq!(v[9], E2eStatus::Lost { missing: 4 }, "{v:?}");
    }

    #[test]
    fn other_frames_pass_untouched() {
        let steps = vec![Step { threat: Threat::Deletion, at: 0, count: 100 }];
        let mut inj = Injector::new(SensorFront::spec(), steps, Duration::ZERO).unwrap();
        let rear = E2eTx::for_message::<SensorRear>().encode(&SensorRear::default()).unwrap();
        let mut out = Vec::new();
        assert_eq!(inj.feed(&rear, &mut out), None);
        assert_eq!(out, vec![Emit::Frame(rear)]);
    }

    #[test]
    fn plans_parse_and_overlaps_are_refused() {
        let p = parse_plan("corruption*5@4000, repetition@1500").unwrap();
        assert_eq!(p[0], Step { threat: Threat::Repetition, at: 1500, count: 1 });
        assert_eq!(p[1], Step { threat: Threat::Corruption, at: 4000, count: 5 });
        assert!(parse_plan("resequencing@10,deletion@11").is_err());
        assert!(parse_plan("deletion*3@10,corruption@12").is_err());
        assert!(parse_plan("teleport@3").unwrap_err().to_string().contains("one of repetition"));
        assert!(parse_plan("").is_err());
        assert!(parse_plan("delay@x").is_err());
        // The plan that overflowed (debug) or wrapped (release) in the overlap check.
        let e = parse_plan("corruption*2@18446744073709551615,delay@18446744073709551615").unwrap_err().to_string();
        assert!(e.contains("frame number must be at most"), "{e}");
        assert!(parse_plan("corruption*0@5").unwrap_err().to_string().contains("count must be in [1,"));
        assert!(parse_plan("corruption*4294967295@5").unwrap_err().to_string().contains("count must be in [1,"));
    }

    #[tokio::test]
    async fn gateway_forwards_both_ways_and_holds_on_delay() {
        let a = dbc::MemBus::new(64, dbc::MemClock::Monotonic);
        let (mut sender, mut gw_up) = (a.join(), a.join());
        let b = dbc::MemBus::new(64, dbc::MemClock::Monotonic);
        let (mut receiver, mut gw_down) = (b.join(), b.join());
        let steps = vec![Step { threat: Threat::Delay, at: 1, count: 1 }];
        let mut inj = Injector::new(SensorFront::spec(), steps, Duration::from_millis(40)).unwrap();
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let gw = tokio::spawn(async move {
            let mut seen = Vec::new();
            let s = run(&mut inj, &mut gw_up, &mut gw_down, async { stop_rx.await.unwrap_or(()) }, |i, _| {
                seen.push(i.threat)
            })
            .await;
            (s, seen)
        });
        let frames = stream(3);
        for f in &frames {
            sender.send(f).await.unwrap();
        }
        let mut t = Vec::new();
        for f in &frames {
            let got = receiver.recv().await.unwrap();
            assert_eq!(got.frame, *f);
            t.push(got.t_ns);
        }
        assert!(t[1] - t[0] >= 40_000_000, "held {} ns", t[1] - t[0]);
        // Back upstream, unchanged.
        let cmd = E2eTx::for_message::<dbc::DamperCommand>().encode(&dbc::DamperCommand::default()).unwrap();
        receiver.send(&cmd).await.unwrap();
        assert_eq!(sender.recv().await.unwrap().frame, cmd);
        stop_tx.send(()).unwrap();
        let (s, seen) = gw.await.unwrap();
        assert_eq!(seen, vec![Threat::Delay]);
        assert_eq!((s.upstream_frames, s.downstream_sent, s.returned, s.injections), (3, 3, 1, 1));
    }

    fn status(mode: dbc::RigMode) -> CanFrame {
        E2eTx::for_message::<dbc::RigStatus>().encode(&dbc::RigStatus { rig_mode: mode, ..Default::default() }).unwrap()
    }

    /// A gated plan: the step waits past its planned frame until three Active statuses in a row
    /// were seen; a fail-safe status resets the count; a burst counts from where it began.
    #[test]
    fn a_gated_step_waits_for_the_receiver_to_be_active() {
        let steps = vec![Step { threat: Threat::Corruption, at: 5, count: 2 }];
        let mut inj =
            Injector::new(SensorFront::spec(), steps, Duration::from_millis(50)).unwrap().waiting_for_active(3);
        let mut hit = Vec::new();
        let mut out = Vec::new();
        for (k, f) in stream(40).iter().enumerate() {
            // Statuses every 4 frames: Active, Active, FailSafe, then Active from frame 12 on.
            if k % 4 == 0 {
                let mode = if k == 8 { dbc::RigMode::FailSafe } else { dbc::RigMode::Active };
                inj.observe_downstream(&status(mode));
            }
            out.clear();
            if let Some(i) = inj.feed(f, &mut out) {
                hit.push(i.frame);
            }
        }
        // Active at 0, 4, FailSafe at 8, Active at 12, 16, 20: open from frame 20.
        assert_eq!(hit, vec![20, 21]);
        assert!(inj.done() && inj.gave_up().is_none());
    }

    #[test]
    fn a_gate_that_never_opens_gives_up_with_its_reason() {
        let steps = vec![Step { threat: Threat::Deletion, at: 2, count: 1 }];
        let mut inj =
            Injector::new(SensorFront::spec(), steps, Duration::from_millis(50)).unwrap().waiting_for_active(5);
        inj.observe_downstream(&status(dbc::RigMode::FailSafe));
        let f = stream(1)[0];
        let mut out = Vec::new();
        for _ in 0..MAX_WAIT_FRAMES + 3 {
            out.clear();
            assert!(inj.feed(&f, &mut out).is_none());
            assert_eq!(out.len(), 1, "every frame forwarded while waiting");
        }
        let why = inj.gave_up().unwrap();
        println!("{why}");
        assert!(why.starts_with("deletion@2: the receiver was not Active in 5 RigStatus frames"), "{why}");
        assert!(!inj.done());
    }
}
