//! An FMU plant in a child process, so that a crash (SIGSEGV in the FMU's code) or a hang in
//! `doStep` ends the child, not the study or the emulator that runs it.
//!
//! The child is the parent's own executable run with [`SUBCOMMAND`]; both `rig` and
//! `plant-emulator` hand that to [`serve`] before parsing their command line. It opens the FMU,
//! checks the map as the parent did, and steps an in-process [`FmuPlant`]. The protocol on its
//! standard input and output, native-endian:
//!
//! - child → parent, once: a status byte (0: started), then the raw outputs (`n` × f64); or a
//!   non-zero byte, a u32 length and a UTF-8 message.
//! - parent → child, per tick: the two commands (2 × f64).
//! - child → parent, per tick: the same status byte and outputs, or the same failure.
//!
//! The parent waits for each answer with `poll` and a wall-time limit: past it the child is
//! killed and the tick fails as a hang. End of file is a crash: the child is reaped and its
//! signal named.

use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::Path;
use std::process::{ChildStdin, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use crate::boundary::PlantModel;
use crate::fmu_map::{FmuMap, RunValues};
use crate::fmu_plant::FmuPlant;

/// The first argument that makes `rig` or `plant-emulator` an FMU host.
pub const SUBCOMMAND: &str = "__fmu-host";

/// The parent's side: the child process and its pipes.
pub struct Child {
    process: std::process::Child,
    stdin: ChildStdin,
    stdout: ChildStdout,
    limit: Duration,
    n: usize,
    buf: Vec<u8>,
}

impl Child {
    /// Starts `exe SUBCOMMAND …` and waits (up to `limit`, and 60 s for the start) for the
    /// FMU's first outputs.
    pub fn spawn(
        exe: &Path,
        fmu: &Path,
        map: &Path,
        run: &RunValues,
        force_commanded: bool,
        n: usize,
        limit: Duration,
    ) -> Result<(Self, Vec<f64>), String> {
        let mut process = Command::new(exe)
            .arg(SUBCOMMAND)
            .arg(fmu)
            .arg(map)
            .arg(if force_commanded { "force" } else { "current" })
            .arg(format!("{:?}", run.speed_m_per_s))
            .arg(&run.track)
            .arg(run.seed.to_string())
            .arg(run.noise_seed.to_string())
            .arg(format!("{:?}", run.duration_s))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("cannot start the FMU's process {}: {e}", exe.display()))?;
        let (Some(stdin), Some(stdout)) = (process.stdin.take(), process.stdout.take()) else {
            let _ = process.kill();
            return Err("the FMU's process has no pipes".into());
        };
        let mut c = Self { process, stdin, stdout, limit, n, buf: vec![0; 8 * n] };
        let mut first = vec![0.0; n];
        c.answer(&mut first, limit.max(Duration::from_secs(60)), "start")?;
        Ok((c, first))
    }

    /// One tick: the commands out, the outputs back.
    pub fn step(&mut self, commands: [f64; 2], out: &mut [f64]) -> Result<(), String> {
        let mut msg = [0u8; 16];
        msg[..8].copy_from_slice(&commands[0].to_ne_bytes());
        msg[8..].copy_from_slice(&commands[1].to_ne_bytes());
        if let Err(e) = self.stdin.write_all(&msg) {
            return Err(self.died(&format!("cannot reach the FMU's process: {e}")));
        }
        self.answer(out, self.limit, "doStep")
    }

    fn answer(&mut self, out: &mut [f64], limit: Duration, what: &str) -> Result<(), String> {
        let deadline = Instant::now() + limit;
        let mut status = [0u8; 1];
        self.read_exact_by(&mut status, deadline, what)?;
        if status[0] != 0 {
            let mut len = [0u8; 4];
            self.read_exact_by(&mut len, deadline, what)?;
            let len = u32::from_ne_bytes(len).min(4096) as usize;
            let mut text = vec![0u8; len];
            self.read_exact_by(&mut text, deadline, what)?;
            return Err(String::from_utf8_lossy(&text).into_owned());
        }
        let mut buf = std::mem::take(&mut self.buf);
        let r = self.read_exact_by(&mut buf, deadline, what);
        for (k, x) in out.iter_mut().enumerate().take(self.n) {
            let mut b = [0u8; 8];
            b.copy_from_slice(&buf[8 * k..8 * k + 8]);
            *x = f64::from_ne_bytes(b);
        }
        self.buf = buf;
        r
    }

    fn read_exact_by(&mut self, buf: &mut [u8], deadline: Instant, what: &str) -> Result<(), String> {
        let mut got = 0;
        while got < buf.len() {
            let left = deadline.saturating_duration_since(Instant::now());
            let mut pfd = libc::pollfd { fd: self.stdout.as_raw_fd(), events: libc::POLLIN, revents: 0 };
            let ms = left.as_millis().min(i32::MAX as u128) as i32;
            // SAFETY: one valid pollfd for the call.
            let r = unsafe { libc::poll(&mut pfd, 1, ms) };
            if r == 0 {
                let _ = self.process.kill();
                let _ = self.process.wait();
                return Err(format!(
                    "the FMU's {what} did not return within {:.3} s of wall time (a hang): its process was killed",
                    self.limit.as_secs_f64()
                ));
            }
            if r < 0 {
                let e = std::io::Error::last_os_error();
                if e.kind() == std::io::ErrorKind::Interrupted {
                    continue;
                }
                return Err(self.died(&format!("poll: {e}")));
            }
            match self.stdout.read(&mut buf[got..]) {
                Ok(0) => return Err(self.died("its process ended")),
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.died(&e.to_string())),
            }
        }
        Ok(())
    }

    /// The child is gone: why, from its exit status.
    fn died(&mut self, what: &str) -> String {
        use std::os::unix::process::ExitStatusExt;
        match self.process.wait() {
            Ok(st) => match st.signal() {
                Some(sig) => format!("the FMU crashed: its process died of signal {sig} ({})", signal_name(sig)),
                None => format!("the FMU's process exited with {st} ({what})"),
            },
            Err(e) => format!("{what}; the FMU's process: {e}"),
        }
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        // Closing its input ends a healthy child; one that does not end is killed.
        let _ = self.process.kill();
        let _ = self.process.wait();
    }
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGILL => "SIGILL",
        libc::SIGABRT => "SIGABRT",
        libc::SIGKILL => "SIGKILL",
        _ => "a signal",
    }
}

/// The child's side: `args` are what follows [`SUBCOMMAND`]. Returns the process's exit code.
pub fn serve(args: &[String]) -> i32 {
    let mut out = std::io::stdout().lock();
    match serve_on(args, &mut std::io::stdin().lock(), &mut out) {
        Ok(()) => 0,
        Err(e) => {
            let _ = fail(&mut out, &e);
            1
        }
    }
}

fn fail(out: &mut impl Write, msg: &str) -> std::io::Result<()> {
    out.write_all(&[1])?;
    out.write_all(&(msg.len() as u32).to_ne_bytes())?;
    out.write_all(msg.as_bytes())?;
    out.flush()
}

fn send(out: &mut impl Write, values: &[f64]) -> std::io::Result<()> {
    let mut b = Vec::with_capacity(1 + 8 * values.len());
    b.push(0);
    for v in values {
        b.extend_from_slice(&v.to_ne_bytes());
    }
    out.write_all(&b)?;
    out.flush()
}

fn serve_on(args: &[String], input: &mut impl Read, out: &mut impl Write) -> Result<(), String> {
    let [fmu, map, kind, speed, track, seed, noise_seed, duration] = args else {
        return Err(format!("{SUBCOMMAND}: expected 8 arguments, got {}", args.len()));
    };
    let num = |s: &str| s.parse::<f64>().map_err(|e| format!("{s}: {e}"));
    let int = |s: &str| s.parse::<u64>().map_err(|e| format!("{s}: {e}"));
    let force = kind == "force";
    let run = RunValues {
        speed_m_per_s: num(speed)?,
        track: track.clone(),
        seed: int(seed)?,
        noise_seed: int(noise_seed)?,
        duration_s: num(duration)?,
    };
    let opened = fmu::Fmu::open(Path::new(fmu)).map_err(|e| e.to_string())?;
    let map = FmuMap::load(Path::new(map), opened.description(), force, 1e-3).map_err(|e| e.to_string())?;
    let mut plant = FmuPlant::new(&opened, map, &run, force).map_err(|e| e.to_string())?;
    send(out, plant.raw_outputs()).map_err(|e| e.to_string())?;
    let mut msg = [0u8; 16];
    loop {
        match input.read_exact(&mut msg) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
            Err(e) => return Err(e.to_string()),
        }
        let c = |k: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&msg[8 * k..8 * k + 8]);
            f64::from_ne_bytes(b)
        };
        plant.apply_commands([c(0), c(1)]);
        match plant.step() {
            Ok(()) => send(out, plant.raw_outputs()).map_err(|e| e.to_string())?,
            Err(f) => {
                // The parent adds the time; the reason is the child's.
                fail(out, &f.reason).map_err(|e| e.to_string())?;
                return Ok(());
            }
        }
    }
}
