//! The SocketCAN backend: a raw CAN socket opened by the `socketcan` crate, driven by tokio.
//!
//! Frames are received with our own `recvmsg` so that two kernel facts come with each frame:
//! the receive timestamp (`SO_TIMESTAMPNS`, taken when the frame entered the network stack, moved
//! onto `CLOCK_MONOTONIC` so that all frame timestamps share one clock that never jumps) and the
//! socket's drop counter (`SO_RXQ_OVFL`). A receiver that falls behind loses frames in the kernel;
//! the counter turns that into a reported [`BusError::RxOverflow`] with the exact count, never a
//! silent loss.

use std::os::fd::AsRawFd as _;

use socketcan::{EmbeddedFrame as _, Socket as _};
use tokio::io::Interest;
use tokio::io::unix::AsyncFd;

use super::{Bus, BusError, BusStats};
use crate::frame::{CanFrame, CanId, TimedFrame, monotonic_ns, realtime_ns};

/// A raw CAN socket bound to one interface.
#[derive(Debug)]
pub struct SocketCanBus {
    spec: String,
    iface: String,
    sock: AsyncFd<socketcan::CanSocket>,
    stats: BusStats,
    /// The kernel's cumulative drop count as of the last receive.
    kernel_drops: u32,
    /// A frame received together with news of earlier drops: the drops are reported first.
    pending: Option<TimedFrame>,
    /// How the kernel's receive stamps (`CLOCK_REALTIME`) map onto `CLOCK_MONOTONIC`.
    clocks: ClockMap,
}

/// Receive buffer asked for: room for about a second of the default schedule. The kernel caps it
/// at `net.core.rmem_max` unless we may force it (root).
const RCVBUF_BYTES: libc::c_int = 4 << 20;

fn set_int_opt(fd: i32, level: libc::c_int, name: libc::c_int, val: libc::c_int) -> std::io::Result<()> {
    // SAFETY: setsockopt reads exactly size_of::<c_int>() bytes from the pointer we pass.
    let rc = unsafe {
        libc::setsockopt(fd, level, name, (&val as *const libc::c_int).cast(), size_of::<libc::c_int>() as u32)
    };
    if rc == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
}

/// One received frame with its kernel metadata.
struct Received {
    can_id: u32,
    len: u8,
    data: [u8; 8],
    kernel_time: Option<libc::timespec>,
    drops: Option<u32>,
}

/// `recvmsg` of one classic CAN frame with `SCM_TIMESTAMPNS` and `SO_RXQ_OVFL` control messages.
fn recv_one(fd: i32) -> std::io::Result<Received> {
    let mut frame: libc::can_frame = unsafe { std::mem::zeroed() };
    // Room for a timespec and a u32 control message, 8-byte aligned.
    let mut ctrl = [0u64; 16];
    let mut iov =
        libc::iovec { iov_base: (&mut frame as *mut libc::can_frame).cast(), iov_len: size_of::<libc::can_frame>() };
    // SAFETY: msghdr is plain data; every pointer in it points into locals that outlive the call.
    let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
    msg.msg_iov = &mut iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctrl.as_mut_ptr().cast();
    msg.msg_controllen = size_of_val(&ctrl);
    // SAFETY: the kernel writes at most iov_len bytes into `frame` and msg_controllen into `ctrl`.
    let n = unsafe { libc::recvmsg(fd, &mut msg, libc::MSG_DONTWAIT) };
    if n < 0 {
        return Err(std::io::Error::last_os_error());
    }
    if n as usize != size_of::<libc::can_frame>() {
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, "short CAN frame (CAN FD socket?)"));
    }
    let mut kernel_time = None;
    let mut drops = None;
    // SAFETY: the CMSG_* macros walk the control buffer the kernel filled, bounded by msg_controllen.
    unsafe {
        let mut c = libc::CMSG_FIRSTHDR(&msg);
        while !c.is_null() {
            let h = &*c;
            if h.cmsg_level == libc::SOL_SOCKET && h.cmsg_type == libc::SCM_TIMESTAMPNS {
                kernel_time = Some(std::ptr::read_unaligned(libc::CMSG_DATA(c).cast::<libc::timespec>()));
            } else if h.cmsg_level == libc::SOL_SOCKET && h.cmsg_type == libc::SO_RXQ_OVFL {
                drops = Some(std::ptr::read_unaligned(libc::CMSG_DATA(c).cast::<u32>()));
            }
            c = libc::CMSG_NXTHDR(&msg, c);
        }
    }
    Ok(Received { can_id: frame.can_id, len: frame.can_dlc, data: frame.data, kernel_time, drops })
}

/// Maps an OS error to the bus error that names its cause. `ErrorKind` is `Uncategorized` for
/// both cases that matter here, so the raw errno decides.
pub fn classify_io_error(iface: &str, e: std::io::Error) -> BusError {
    let iface = iface.to_string();
    match e.raw_os_error() {
        Some(libc::ENODEV) | Some(libc::ENXIO) => BusError::NoSuchInterface { iface },
        Some(libc::EAFNOSUPPORT) | Some(libc::EPROTONOSUPPORT) => BusError::NoCanSupport { iface },
        Some(libc::ENETDOWN) => BusError::InterfaceDown { iface },
        _ => BusError::Io { iface, source: e },
    }
}

impl SocketCanBus {
    /// Opens a raw CAN socket on `iface` (for example `vcan0`) with kernel receive timestamps
    /// and drop counting. Must be called inside a tokio runtime.
    pub fn open(iface: &str) -> Result<Self, BusError> {
        Self::open_with_rcvbuf(iface, RCVBUF_BYTES)
    }

    /// Like [`SocketCanBus::open`] with a chosen kernel receive buffer size in bytes (tests use a
    /// small one to provoke and check overflow reports).
    pub fn open_with_rcvbuf(iface: &str, rcvbuf_bytes: i32) -> Result<Self, BusError> {
        // Ask for an AF_CAN socket before resolving the name: on a kernel without CAN the name
        // lookup would fail first, and "no such device" would hide the real cause.
        let err = |e| classify_io_error(iface, e);
        probe_af_can().map_err(err)?;
        let sock = socketcan::CanSocket::open(iface).map_err(err)?;
        sock.set_nonblocking(true).map_err(err)?;
        let fd = sock.as_raw_fd();
        set_int_opt(fd, libc::SOL_SOCKET, libc::SO_TIMESTAMPNS, 1).map_err(err)?;
        set_int_opt(fd, libc::SOL_SOCKET, libc::SO_RXQ_OVFL, 1).map_err(err)?;
        // Best effort: a larger queue only makes overflow rarer; overflow is reported either way.
        if set_int_opt(fd, libc::SOL_SOCKET, libc::SO_RCVBUFFORCE, rcvbuf_bytes).is_err() {
            let _ = set_int_opt(fd, libc::SOL_SOCKET, libc::SO_RCVBUF, rcvbuf_bytes);
        }
        if tokio::runtime::Handle::try_current().is_err() {
            return Err(BusError::Io {
                iface: iface.to_string(),
                source: std::io::Error::other("SocketCAN buses must be opened inside a tokio runtime"),
            });
        }
        // SAFETY: the socket owns its descriptor and keeps it open, unchanged, until it is
        // dropped together with the AsyncFd.
        let sock = unsafe { AsyncFd::register(sock) }.map_err(|e| err(e.into()))?;
        Ok(Self {
            spec: format!("socketcan:{iface}"),
            iface: iface.to_string(),
            sock,
            stats: BusStats::default(),
            kernel_drops: 0,
            pending: None,
            clocks: ClockMap::measured(),
        })
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    fn to_socketcan(frame: &CanFrame) -> Option<socketcan::CanFrame> {
        let id: socketcan::Id = if frame.id().is_extended() {
            socketcan::ExtendedId::new(frame.id().raw())?.into()
        } else {
            socketcan::StandardId::new(frame.id().raw() as u16)?.into()
        };
        socketcan::CanFrame::new(id, frame.data())
    }

    /// Turns a raw receive into a frame, or `None` (counted) for remote and error frames; drop
    /// news becomes an overflow error with the frame kept for the next call.
    fn accept(&mut self, r: Received) -> Result<Option<TimedFrame>, BusError> {
        let t_ns = match r.kernel_time {
            Some(t) => self.clocks.stamp(t),
            None => monotonic_ns(),
        };
        let frame = if r.can_id & (libc::CAN_RTR_FLAG | libc::CAN_ERR_FLAG) != 0 {
            None
        } else if r.can_id & libc::CAN_EFF_FLAG != 0 {
            CanId::extended(r.can_id & libc::CAN_EFF_MASK)
        } else {
            CanId::standard((r.can_id & libc::CAN_SFF_MASK) as u16)
        }
        .and_then(|id| CanFrame::from_padded(id, r.len.min(8), r.data))
        .map(|frame| TimedFrame { t_ns, frame });
        match frame {
            Some(_) => self.stats.rx_frames += 1,
            None => self.stats.rx_ignored += 1,
        }
        if let Some(total) = r.drops {
            let dropped = total.wrapping_sub(self.kernel_drops);
            self.kernel_drops = total;
            if dropped > 0 {
                self.stats.rx_dropped += u64::from(dropped);
                self.pending = frame;
                return Err(BusError::RxOverflow { bus: self.spec.clone(), dropped: u64::from(dropped) });
            }
        }
        Ok(frame)
    }
}

/// Creates and closes one raw CAN socket: fails with EAFNOSUPPORT where the kernel has no CAN.
pub fn probe_af_can() -> std::io::Result<()> {
    // SAFETY: plain syscalls on a descriptor we own and close before returning.
    unsafe {
        let fd = libc::socket(libc::PF_CAN, libc::SOCK_RAW | libc::SOCK_CLOEXEC, libc::CAN_RAW);
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        libc::close(fd);
    }
    Ok(())
}

/// The kernel stamps a received frame with `CLOCK_REALTIME`; the daemon and the recorder work on
/// `CLOCK_MONOTONIC`. Reading both clocks afresh per frame let a preemption between the two reads
/// shift one frame by milliseconds, and recorded stamps went backwards (−2.0 ms on an
/// idle VM, 1–3 places per 5000 frames). Instead one offset is measured robustly (the tightest of
/// several monotonic–realtime–monotonic bracketings), refreshed once a second to follow clock
/// slewing, and the stamps handed out never decrease.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ClockMap {
    /// `CLOCK_REALTIME − CLOCK_MONOTONIC`, ns.
    offset_ns: i128,
    /// When it was measured, monotonic ns.
    measured_at_ns: u64,
    /// The last stamp handed out.
    last_ns: u64,
}

impl ClockMap {
    /// Refresh period of the offset.
    const REFRESH_NS: u64 = 1_000_000_000;

    pub(crate) fn measured() -> Self {
        let (offset_ns, measured_at_ns) = measure_offset(realtime_ns, monotonic_ns);
        Self { offset_ns, measured_at_ns, last_ns: 0 }
    }

    /// A kernel receive stamp on the monotonic clock, never before the previous one.
    fn stamp(&mut self, t: libc::timespec) -> u64 {
        let now = monotonic_ns();
        if now.saturating_sub(self.measured_at_ns) >= Self::REFRESH_NS {
            (self.offset_ns, self.measured_at_ns) = measure_offset(realtime_ns, monotonic_ns);
        }
        let rt = i128::from(t.tv_sec) * 1_000_000_000 + i128::from(t.tv_nsec);
        let mono = u64::try_from((rt - self.offset_ns).max(0)).unwrap_or(u64::MAX);
        self.last_ns = self.last_ns.max(mono);
        self.last_ns
    }
}

/// `realtime − monotonic` from the tightest of 8 bracketings `m0, r, m1` (the one least likely
/// to have been preempted), and the monotonic time of the measurement.
pub(crate) fn measure_offset(realtime: impl Fn() -> u64, monotonic: impl Fn() -> u64) -> (i128, u64) {
    let mut best = (u64::MAX, 0i128, 0u64);
    for _ in 0..8 {
        let m0 = monotonic();
        let r = realtime();
        let m1 = monotonic();
        let width = m1.saturating_sub(m0);
        if width < best.0 {
            let mid = m0 + width / 2;
            best = (width, i128::from(r) - i128::from(mid), mid);
        }
    }
    (best.1, best.2)
}

impl Bus for SocketCanBus {
    async fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        let Some(f) = Self::to_socketcan(frame) else {
            // Cannot happen for a checked CanFrame; report rather than panic.
            return Err(BusError::Io {
                iface: self.iface.clone(),
                source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "frame not representable"),
            });
        };
        self.sock
            .async_io(Interest::WRITABLE, |s| s.write_frame(&f))
            .await
            .map_err(|e| classify_io_error(&self.iface, e))?;
        self.stats.tx_frames += 1;
        Ok(())
    }

    async fn recv(&mut self) -> Result<TimedFrame, BusError> {
        if let Some(f) = self.pending.take() {
            return Ok(f);
        }
        loop {
            let r = self
                .sock
                .async_io(Interest::READABLE, |s| recv_one(s.as_raw_fd()))
                .await
                .map_err(|e| classify_io_error(&self.iface, e))?;
            if let Some(f) = self.accept(r)? {
                return Ok(f);
            }
        }
    }

    fn try_recv(&mut self) -> Result<Option<TimedFrame>, BusError> {
        if let Some(f) = self.pending.take() {
            return Ok(Some(f));
        }
        loop {
            match recv_one(self.sock.get_ref().as_raw_fd()) {
                Ok(r) => {
                    if let Some(f) = self.accept(r)? {
                        return Ok(Some(f));
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) => return Err(classify_io_error(&self.iface, e)),
            }
        }
    }

    fn spec(&self) -> &str {
        &self.spec
    }

    fn stats(&self) -> BusStats {
        self.stats
    }
}

#[cfg(test)]
mod clock_tests {
    use super::*;
    use std::cell::Cell;

    #[test]
    fn the_offset_comes_from_the_unpreempted_bracketing() {
        // Monotonic reads at 0, 10 | 5000 (preempted), 5010 | 5020, 5021 | ...; realtime is
        // monotonic + 1e9 exactly, read after the first monotonic read of each bracketing.
        let t = Cell::new(0u64);
        let reads = Cell::new(0u32);
        let mono = || {
            let k = reads.get();
            reads.set(k + 1);
            // The first bracketing is preempted for 4990 ns between its reads.
            let step = if k == 1 { 4990 } else { 1 };
            t.set(t.get() + step);
            t.get()
        };
        let rt = || t.get() + 1_000_000_000;
        let (offset, _) = measure_offset(rt, mono);
        assert!((offset - 1_000_000_000).abs() <= 1, "offset {offset}");
    }

    #[test]
    fn stamps_never_go_backwards() {
        let mut c = ClockMap::measured();
        let now_rt = realtime_ns();
        let ts = |ns: u64| libc::timespec { tv_sec: (ns / 1_000_000_000) as i64, tv_nsec: (ns % 1_000_000_000) as i64 };
        let a = c.stamp(ts(now_rt));
        let b = c.stamp(ts(now_rt - 2_000_000)); // a stamp 2 ms older than the last
        let d = c.stamp(ts(now_rt + 1_000_000));
        assert!(b >= a && d > b, "{a} {b} {d}");
        assert!(d - a >= 999_000 && d - a <= 1_001_000, "1 ms later maps to 1 ms later: {}", d - a);
        let mono = monotonic_ns();
        assert!(a.abs_diff(mono) < 50_000_000, "a stamp of now maps near now: {a} vs {mono}");
    }
}
