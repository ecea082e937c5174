//! Processor in the loop: the plant here, the firmware image on QEMU, one request per tick over an
//! emulated serial link (`firmware::pil` on the MCU, [`LinkClient`] here).
//!
//! [`QemuImage`] boots `firmware-image` on QEMU with UART0 attached to a Unix socket; [`PilBrain`]
//! is a [`Brain`] whose ticks are link exchanges, so [`ClosedLoop::run_with`] closes the same
//! loop as the in-process controller. [`Loopback`] runs the MCU side's `Server` in this process
//! (tests of the protocol without QEMU). Every exchange waits at most [`LinkClient::timeout`], so a
//! hung image fails the run instead of stalling it.

use crate::closed_loop::{Brain, ClosedLoop, Sample};
use crate::sim_hal::SimHal;
use firmware::controller::{Controller, Telemetry, Tuning};
use firmware::mpc::PlannerFloat;
use firmware::pil::{self, Bench, Request, Server, Stats, TickReport, kind};
use hal::link::{self, Decoder, HEADER_LEN, LinkError, MAX_FRAME, MAX_PAYLOAD};
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::ValveSink;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Faults the client injects to exercise the MCU's rejection path (0 = never).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Injection {
    /// Before every n-th request, send a copy with one payload bit flipped.
    pub corrupt_every: u32,
    /// Before every n-th request, send a copy numbered two ahead (out of order).
    pub reorder_every: u32,
}

/// What the client saw on the link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Requests completed.
    pub requests: u64,
    /// Corrupted copies injected.
    pub injected_corrupt: u64,
    /// Out-of-order copies injected.
    pub injected_reorder: u64,
    /// NAKs received for injected copies, by reason.
    pub nak_checksum: u64,
    /// NAKs received for out-of-order copies.
    pub nak_order: u64,
    /// Other NAKs (each followed by a retransmission).
    pub nak_other: u64,
    /// Replies that failed their checksum (each followed by a retransmission).
    pub bad_replies: u64,
    /// Bytes sent and received.
    pub bytes: u64,
}

/// The host end of the link over any byte stream.
#[derive(Debug)]
pub struct LinkClient<T> {
    io: T,
    seq: u16,
    decoder: Decoder,
    inject: Injection,
    /// Counters.
    pub counters: LinkCounters,
    /// Longest wait for one reply before the run fails.
    pub timeout: Duration,
    rx: std::collections::VecDeque<u8>,
}

/// One reply: kind, sequence number and payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// Message kind.
    pub kind: u8,
    /// Sequence number (the request's; for a NAK, the one the MCU expects).
    pub seq: u16,
    /// Payload bytes.
    pub payload: Vec<u8>,
}

/// Attempts per request before the run fails.
const ATTEMPTS: u32 = 5;

impl<T: Read + Write> LinkClient<T> {
    /// A client over `io`.
    pub fn new(io: T, inject: Injection) -> Self {
        LinkClient {
            io,
            seq: 0,
            decoder: Decoder::new(),
            inject,
            counters: LinkCounters::default(),
            timeout: Duration::from_secs(30),
            rx: std::collections::VecDeque::with_capacity(4096),
        }
    }

    fn frame(kind: u8, seq: u16, payload: &[u8]) -> Result<Vec<u8>, String> {
        let mut out = [0u8; MAX_FRAME];
        let n = link::encode(kind, seq, payload, &mut out).ok_or("request too long")?;
        Ok(out[..n].to_vec())
    }

    /// Sends `bytes`, then waits for the next frame: a valid one or a rejected one.
    fn exchange(&mut self, bytes: &[u8]) -> Result<Result<Reply, LinkError>, String> {
        self.io
            .write_all(bytes)
            .and_then(|_| self.io.flush())
            .map_err(|e| format!("link write: {e}"))?;
        self.counters.bytes += bytes.len() as u64;
        let start = Instant::now();
        let mut buf = [0u8; 1024];
        loop {
            while let Some(b) = self.rx.pop_front() {
                if let Some(r) = self.decoder.push(b) {
                    return Ok(r.map(|f| Reply {
                        kind: f.kind,
                        seq: f.seq,
                        payload: f.payload().to_vec(),
                    }));
                }
            }
            if start.elapsed() > self.timeout {
                return Err(format!(
                    "no reply from the MCU within {:.0} s (request {})",
                    self.timeout.as_secs_f64(),
                    self.seq
                ));
            }
            match self.io.read(&mut buf) {
                Ok(0) => return Err("the MCU closed the link".into()),
                Ok(n) => {
                    self.counters.bytes += n as u64;
                    self.rx.extend(&buf[..n]);
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(format!("link read: {e}")),
            }
        }
    }

    /// Sends an injected bad copy and checks that the MCU rejects it with `want`.
    fn inject_bad(&mut self, bytes: Vec<u8>, want: LinkError) -> Result<(), String> {
        match self.exchange(&bytes)? {
            Ok(r) if r.kind == kind::NAK => {
                let why = pil::decode_nak(&r.payload).map_err(|e| format!("bad NAK: {e:?}"))?;
                if why != want {
                    return Err(format!("injected {want:?} answered with NAK {why:?}"));
                }
                match want {
                    LinkError::OutOfOrder => self.counters.nak_order += 1,
                    _ => self.counters.nak_checksum += 1,
                }
                Ok(())
            }
            other => Err(format!(
                "the MCU accepted an injected {want:?} frame: {other:?}"
            )),
        }
    }

    /// One request and its reply, retransmitting after a NAK or a corrupt reply.
    pub fn request(&mut self, req: &Request) -> Result<Reply, String> {
        let mut payload = [0u8; MAX_PAYLOAD];
        let n = pil::encode_request(req, &mut payload).ok_or("request payload too long")?;
        let kind_byte = pil::request_kind(req);
        self.seq = self.seq.wrapping_add(1);
        let good = Self::frame(kind_byte, self.seq, &payload[..n])?;
        let count = self.counters.requests + 1;
        // The very first request fixes the MCU's sequence origin, so faults start after it.
        if count > 1 {
            if self.inject.corrupt_every > 0
                && count.is_multiple_of(self.inject.corrupt_every as u64)
            {
                let mut bad = good.clone();
                // Flip a bit in the middle of the payload (or in the checksum of an empty one).
                let at = if n > 0 {
                    HEADER_LEN + n / 2
                } else {
                    bad.len() - 1
                };
                bad[at] ^= 0x10;
                self.counters.injected_corrupt += 1;
                self.inject_bad(bad, LinkError::Checksum)?;
            }
            if self.inject.reorder_every > 0
                && count.is_multiple_of(self.inject.reorder_every as u64)
            {
                let ahead = Self::frame(kind_byte, self.seq.wrapping_add(2), &payload[..n])?;
                self.counters.injected_reorder += 1;
                self.inject_bad(ahead, LinkError::OutOfOrder)?;
            }
        }
        for _ in 0..ATTEMPTS {
            match self.exchange(&good)? {
                Ok(r) if r.kind == kind::NAK => self.counters.nak_other += 1,
                Ok(r) if r.seq == self.seq => {
                    self.counters.requests += 1;
                    return Ok(r);
                }
                // A late reply to an earlier request: wait for ours by asking again (the MCU
                // answers a repeat from its cache).
                Ok(_) => {}
                Err(_) => self.counters.bad_replies += 1,
            }
        }
        Err(format!(
            "request {} (kind {kind_byte:#04x}) failed {ATTEMPTS} times",
            self.seq
        ))
    }

    /// The MCU's counters.
    pub fn stats(&mut self) -> Result<Stats, String> {
        let r = self.request(&Request::Stats)?;
        expect(&r, kind::STATS_REPLY)?;
        pil::decode_stats(&r.payload).map_err(|e| format!("stats reply: {e:?}"))
    }
}

fn expect(r: &Reply, kind_byte: u8) -> Result<(), String> {
    if r.kind == kind_byte {
        Ok(())
    } else {
        Err(format!(
            "expected a reply of kind {kind_byte:#04x}, got {:#04x}",
            r.kind
        ))
    }
}

/// The MCU side in this process: the firmware's link server, controller and benchmark planner
/// behind an in-memory byte stream.
#[derive(Debug)]
pub struct Loopback<P: PlannerFloat = f64> {
    ctrl: Box<Controller<P>>,
    bench: Box<Bench<P>>,
    server: Box<Server>,
    out: std::collections::VecDeque<u8>,
}

impl<P: PlannerFloat> Loopback<P> {
    /// A fresh controller of `tuning` (planner in `P`) behind the server.
    pub fn new(tuning: Tuning) -> Self {
        Loopback {
            ctrl: Box::new(Controller::new(tuning)),
            bench: Box::default(),
            server: Box::default(),
            out: Default::default(),
        }
    }
}

impl<P: PlannerFloat> Write for Loopback<P> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        for b in buf {
            if let Some(reply) =
                self.server
                    .on_byte(*b, &mut self.ctrl, &mut self.bench, &mut pil::NoStopwatch)
            {
                self.out.extend(reply);
            }
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<P: PlannerFloat> Read for Loopback<P> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.out.is_empty() {
            return Err(std::io::ErrorKind::WouldBlock.into());
        }
        let n = buf.len().min(self.out.len());
        for (d, s) in buf.iter_mut().zip(self.out.drain(..n)) {
            *d = s;
        }
        Ok(n)
    }
}

/// Per-tick instruction counts the MCU reported.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TickCounts {
    /// Balance ticks.
    pub balance: Vec<BalanceCount>,
    /// Servo ticks: instructions.
    pub servo: Vec<u32>,
}

/// One balance tick's instruction counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BalanceCount {
    /// The whole tick.
    pub instructions: u32,
    /// A plan was made in it.
    pub planned: bool,
    /// Per stage (`firmware::controller::STAGES`).
    pub stages: [u32; firmware::controller::N_STAGES],
}

impl TickCounts {
    /// Balance-tick counts split into ticks that made a plan and ticks that did not.
    pub fn balance_split(&self) -> (Vec<u32>, Vec<u32>) {
        let pick = |planned: bool| {
            self.balance
                .iter()
                .filter(|b| b.planned == planned)
                .map(|b| b.instructions)
                .collect()
        };
        (pick(true), pick(false))
    }
}

/// The controller on the far end of a link, as a [`Brain`].
#[derive(Debug)]
pub struct PilBrain<T> {
    /// The link.
    pub client: LinkClient<T>,
    /// What the MCU reported per tick.
    pub counts: TickCounts,
}

impl<T: Read + Write> PilBrain<T> {
    /// A brain over `client`.
    pub fn new(client: LinkClient<T>) -> Self {
        PilBrain {
            client,
            counts: TickCounts::default(),
        }
    }
}

impl<T: Read + Write> Brain for PilBrain<T> {
    fn servo(&mut self, hal: &mut SimHal) -> Result<(), String> {
        let mut loads = LoadFrame::default();
        let read = hal.read_loads(&mut loads).map(|()| loads).map_err(|e| e.0);
        let r = self.client.request(&Request::Loads(read))?;
        expect(&r, kind::VALVES)?;
        let (instr, cmd) =
            pil::decode_valves(&r.payload).map_err(|e| format!("valve reply: {e:?}"))?;
        self.counts.servo.push(instr);
        if let Some(cmd) = cmd {
            // As the controller does: a rejected command is dropped (the HAL says why).
            let _ = hal.write(&cmd);
        }
        Ok(())
    }

    fn balance(&mut self, hal: &mut SimHal) -> Result<Telemetry, String> {
        let mut frame = SensorFrame::default();
        let read = SensorSource::read(hal, &mut frame)
            .map(|()| frame)
            .map_err(|e| e.0);
        let r = self.client.request(&Request::Sensor(read))?;
        expect(&r, kind::TELEMETRY)?;
        let rep =
            pil::decode_tick_report(&r.payload).map_err(|e| format!("telemetry reply: {e:?}"))?;
        self.counts.balance.push(BalanceCount {
            instructions: rep.instructions,
            planned: rep.planned,
            stages: rep.stages,
        });
        Ok(rep.telemetry)
    }
}

/// Which emulated board an image runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Board {
    /// QEMU `mps2-an500`: Cortex-M7 with a double-precision FPU (the reference target); the
    /// image plans in f64.
    CortexM7,
    /// QEMU `mps2-an386`: Cortex-M4F with a single-precision FPU; the image plans in f32 (the
    /// capture-point form, accurate in f32).
    CortexM4F,
}

impl Board {
    /// The image's planner runs in f32.
    pub fn plans_in_f32(self) -> bool {
        self == Board::CortexM4F
    }

    /// QEMU machine and CPU names.
    pub fn qemu_machine(self) -> (&'static str, &'static str) {
        match self {
            Board::CortexM7 => ("mps2-an500", "cortex-m7"),
            Board::CortexM4F => ("mps2-an386", "cortex-m4"),
        }
    }
}

/// The repository root (host-sim's parent folder).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// The QEMU binary: `$QEMU_SYSTEM_ARM`, else the copy `.ci/install-qemu` unpacks under
/// `target/qemu`, else `qemu-system-arm` on the PATH.
pub fn qemu_binary() -> PathBuf {
    if let Some(p) = std::env::var_os("QEMU_SYSTEM_ARM") {
        return PathBuf::from(p);
    }
    let local = repo_root().join("target/qemu/usr/bin/qemu-system-arm");
    if local.exists() {
        return local;
    }
    PathBuf::from("qemu-system-arm")
}

/// Builds the firmware image for `board` (release, LTO) and returns the ELF's path.
pub fn build_image(board: Board, extra_features: &[&str]) -> Result<PathBuf, String> {
    build_image_with(board, extra_features, false)
}

/// [`build_image`], optionally with `-Z emit-stack-sizes` (a `.stack_sizes` section per function;
/// unstable, enabled on the stable toolchain with `RUSTC_BOOTSTRAP=1`). Each variant has its own
/// target folder under `target/image/`.
pub fn build_image_with(
    board: Board,
    extra_features: &[&str],
    stack_sizes: bool,
) -> Result<PathBuf, String> {
    let dir = repo_root().join("firmware/image");
    let mut features: Vec<&str> = extra_features.to_vec();
    let (cpu, board_name) = match board {
        Board::CortexM7 => ("cortex-m7", "m7"),
        Board::CortexM4F => {
            features.push("part-f405");
            ("cortex-m4", "m4f")
        }
    };
    let mut sub = board_name.to_string();
    for f in extra_features {
        sub.push('-');
        sub.push_str(f);
    }
    let mut flags = format!("-C link-arg=-Tlink.x -C target-cpu={cpu}");
    if stack_sizes {
        sub.push_str("-stack-sizes");
        flags.push_str(" -Z emit-stack-sizes");
    }
    let target_dir = repo_root().join("target/image").join(sub);
    let mut cmd = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    cmd.current_dir(&dir)
        .args(["build", "--release", "--quiet", "--target-dir"])
        .arg(&target_dir)
        // Replaces the config file's flags (cargo takes RUSTFLAGS over target.*.rustflags; an
        // inherited CARGO_ENCODED_RUSTFLAGS would take precedence over both).
        .env("RUSTFLAGS", flags)
        .env_remove("CARGO_ENCODED_RUSTFLAGS");
    if stack_sizes {
        cmd.env("RUSTC_BOOTSTRAP", "1");
    }
    if !features.is_empty() {
        cmd.args(["--features", &features.join(",")]);
    }
    let status = cmd
        .status()
        .map_err(|e| format!("running cargo for the image: {e}"))?;
    if !status.success() {
        return Err(format!(
            "building the {board_name} image with features {features:?} failed ({status})"
        ));
    }
    Ok(target_dir.join("thumbv7em-none-eabihf/release/firmware-image"))
}

/// The byte transport between this process and the image on QEMU.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// Semihosting block transfers over two host FIFOs: a frame per call (the default; see the
    /// README's profile for the measured speed-up).
    #[default]
    Semihosting,
    /// UART0 on a Unix socket: the emulated CMSDK UART moves one byte per QEMU event-loop turn,
    /// as a serial line would (the real board's link, kept as the reference).
    Uart,
}

/// An open link to the image: the frames and their bytes are the same over either transport.
#[derive(Debug)]
pub enum Link {
    /// UART0's socket.
    Uart(std::os::unix::net::UnixStream),
    /// The semihosting FIFOs.
    Fifos(FifoLink),
}

impl Read for Link {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        match self {
            Link::Uart(s) => s.read(buf),
            Link::Fifos(f) => f.read(buf),
        }
    }
}

impl Write for Link {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Link::Uart(s) => s.write(buf),
            Link::Fifos(f) => f.tx.write(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Link::Uart(s) => s.flush(),
            Link::Fifos(f) => f.tx.flush(),
        }
    }
}

/// The host ends of the semihosting FIFOs: writes go straight to `pil.to-mcu`; a reader thread
/// drains `pil.from-mcu` into a channel, so a read waits at most 200 ms (the client's timeout
/// then decides) and a hung image never blocks this process.
#[derive(Debug)]
pub struct FifoLink {
    tx: std::fs::File,
    rx: std::sync::mpsc::Receiver<Vec<u8>>,
    pending: Vec<u8>,
    at: usize,
}

impl Read for FifoLink {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        use std::sync::mpsc::RecvTimeoutError;
        if self.at == self.pending.len() {
            match self.rx.recv_timeout(Duration::from_millis(200)) {
                Ok(chunk) => {
                    self.pending = chunk;
                    self.at = 0;
                }
                Err(RecvTimeoutError::Timeout) => {
                    return Err(std::io::ErrorKind::TimedOut.into());
                }
                Err(RecvTimeoutError::Disconnected) => return Ok(0),
            }
        }
        let n = buf.len().min(self.pending.len() - self.at);
        buf[..n].copy_from_slice(&self.pending[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

impl FifoLink {
    /// Makes the FIFOs in `dir` and opens the host ends without blocking (the image opens its
    /// ends when it boots). `stop` ends the reader thread once QEMU has gone.
    fn create(
        dir: &Path,
        stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    ) -> Result<FifoLink, String> {
        use nix::fcntl::{FcntlArg, OFlag, fcntl};
        use nix::sys::stat::Mode;
        use std::os::unix::fs::OpenOptionsExt;
        let (to, from) = (dir.join("pil.to-mcu"), dir.join("pil.from-mcu"));
        for p in [&to, &from] {
            nix::unistd::mkfifo(p, Mode::S_IRUSR | Mode::S_IWUSR)
                .map_err(|e| format!("mkfifo {}: {e}", p.display()))?;
        }
        // Read-write: on Linux opening a FIFO so never waits for the other end.
        let tx = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&to)
            .map_err(|e| format!("{}: {e}", to.display()))?;
        // Read-only, opened non-blocking (no writer yet), then switched to blocking reads.
        let mut rx_file = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(OFlag::O_NONBLOCK.bits())
            .open(&from)
            .map_err(|e| format!("{}: {e}", from.display()))?;
        fcntl(&rx_file, FcntlArg::F_SETFL(OFlag::empty())).map_err(|e| format!("fcntl: {e}"))?;
        let (send, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 4096];
            loop {
                match rx_file.read(&mut buf) {
                    Ok(n) if n > 0 => {
                        if send.send(buf[..n].to_vec()).is_err() {
                            return;
                        }
                    }
                    // No writer: not connected yet, or QEMU has gone.
                    Ok(_) => {
                        if stop.load(std::sync::atomic::Ordering::Relaxed) {
                            return;
                        }
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(_) => return,
                }
            }
        });
        Ok(FifoLink {
            tx,
            rx,
            pending: Vec::new(),
            at: 0,
        })
    }
}

/// An image running on QEMU, linked over `Transport`. Killed when dropped.
#[derive(Debug)]
pub struct QemuImage {
    child: Child,
    /// The run's folder: the socket or FIFOs, and the console log.
    dir: PathBuf,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl QemuImage {
    /// Boots `elf` on `board` under `-icount shift=0` (one instruction = 1 ns of virtual time,
    /// so SysTick counts instructions) and connects to it over `transport`.
    pub fn boot(
        elf: &Path,
        board: Board,
        transport: Transport,
    ) -> Result<(QemuImage, Link), String> {
        use std::os::unix::net::UnixListener;
        let elf = elf
            .canonicalize()
            .map_err(|e| format!("no image at {}: {e}", elf.display()))?;
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("pil-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let socket = dir.join("uart.sock");
        // The host end, before QEMU starts: a listening socket (the UART connects to it) or the
        // FIFOs (ready as they are).
        enum HostEnd {
            Uart(UnixListener),
            Fifos(FifoLink),
        }
        let host_end = match transport {
            Transport::Uart => {
                let l = UnixListener::bind(&socket)
                    .map_err(|e| format!("{}: {e}", socket.display()))?;
                l.set_nonblocking(true)
                    .map_err(|e| format!("socket: {e}"))?;
                HostEnd::Uart(l)
            }
            Transport::Semihosting => HostEnd::Fifos(FifoLink::create(&dir, stop.clone())?),
        };
        let (machine, cpu) = board.qemu_machine();
        let qemu = qemu_binary();
        let console = dir.join("console");
        let out =
            std::fs::File::create(&console).map_err(|e| format!("{}: {e}", console.display()))?;
        let mut cmd = Command::new(&qemu);
        cmd.current_dir(&dir)
            .args([
                "-machine",
                machine,
                "-cpu",
                cpu,
                "-nographic",
                "-monitor",
                "none",
            ])
            .args(["-semihosting-config", "enable=on,target=native"])
            .args(["-icount", "shift=0,align=off,sleep=off"]);
        match host_end {
            HostEnd::Uart(_) => cmd
                .arg("-chardev")
                .arg(format!("socket,id=pil,path={}", socket.display()))
                .args(["-serial", "chardev:pil"]),
            HostEnd::Fifos(_) => cmd.args(["-serial", "null"]),
        };
        let child = cmd
            .arg("-kernel")
            .arg(&elf)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                format!(
                    "starting {}: {e} (install it with .ci/install-qemu, or set QEMU_SYSTEM_ARM)",
                    qemu.display()
                )
            })?;
        let mut img = QemuImage { child, dir, stop };
        let listener = match host_end {
            HostEnd::Uart(l) => l,
            HostEnd::Fifos(f) => return Ok((img, Link::Fifos(f))),
        };
        let start = Instant::now();
        let stream = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if let Ok(Some(st)) = img.child.try_wait() {
                        let mut err = String::new();
                        if let Some(mut e) = img.child.stderr.take() {
                            let _ = e.read_to_string(&mut err);
                        }
                        return Err(format!("QEMU exited ({st}) before connecting: {err}"));
                    }
                    if start.elapsed() > Duration::from_secs(20) {
                        return Err("QEMU did not connect to the link within 20 s".into());
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(format!("socket accept: {e}")),
            }
        };
        stream
            .set_nonblocking(false)
            .and_then(|_| stream.set_read_timeout(Some(Duration::from_millis(200))))
            .map_err(|e| format!("socket: {e}"))?;
        Ok((img, Link::Uart(stream)))
    }

    /// What the image printed on its semihosting console so far (the boot banner).
    pub fn console(&self) -> String {
        std::fs::read_to_string(self.dir.join("console")).unwrap_or_default()
    }
}

impl Drop for QemuImage {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// How far two runs of the same scenario are apart.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrajectoryDiff {
    /// Samples compared.
    pub samples: usize,
    /// Largest COM distance (m).
    pub com_m: f64,
    /// Largest pelvis distance (m).
    pub pelvis_m: f64,
    /// Largest foot-position distance (m).
    pub feet_m: f64,
    /// Largest difference of the controller's estimated COM (m).
    pub com_estimate_m: f64,
    /// Samples whose stepping phase differs.
    pub phase_mismatches: usize,
}

/// Compares two 400 Hz logs sample by sample.
pub fn compare(a: &[Sample], b: &[Sample]) -> TrajectoryDiff {
    let d3 = crate::push::dist::<3>;
    let mut d = TrajectoryDiff {
        samples: a.len().min(b.len()),
        ..TrajectoryDiff::default()
    };
    for (s, t) in a.iter().zip(b.iter()) {
        d.com_m = d.com_m.max(d3(&s.com, &t.com));
        d.pelvis_m = d.pelvis_m.max(d3(&s.pelvis, &t.pelvis));
        d.feet_m = d
            .feet_m
            .max(d3(&s.feet[0], &t.feet[0]))
            .max(d3(&s.feet[1], &t.feet[1]));
        let e = |x: &[f32; 3]| [x[0] as f64, x[1] as f64, x[2] as f64];
        d.com_estimate_m = d
            .com_estimate_m
            .max(d3(&e(&s.telemetry.com), &e(&t.telemetry.com)));
        if s.telemetry.phase != t.telemetry.phase {
            d.phase_mismatches += 1;
        }
    }
    d
}

/// A closed-loop run with the controller across a link; returns the brain (counts, link
/// counters) after `seconds`.
pub fn run_over<T: Read + Write>(
    cl: &mut ClosedLoop,
    client: LinkClient<T>,
    seconds: f64,
) -> Result<PilBrain<T>, String> {
    let mut brain = PilBrain::new(client);
    cl.run_with(&mut brain, seconds)?;
    Ok(brain)
}

/// Options of a PIL run.
#[derive(Debug, Clone, PartialEq)]
pub struct PilOptions {
    /// The emulated board.
    pub board: Board,
    /// A prebuilt image (default: build it, with the `lookahead2` feature for a push planned two
    /// footsteps ahead; a prebuilt one must match the push's lookahead).
    pub image: Option<PathBuf>,
    /// Link faults to inject.
    pub inject: Injection,
    /// The byte transport to QEMU.
    pub transport: Transport,
}

/// A push run twice, in process and processor-in-the-loop, and how they compare.
#[derive(Debug)]
pub struct PilRun {
    /// The in-process run.
    pub host: ClosedLoop,
    /// Its outcome.
    pub host_outcome: crate::closed_loop::Outcome,
    /// The run with the controller on the emulated MCU.
    pub pil: ClosedLoop,
    /// Its outcome.
    pub pil_outcome: crate::closed_loop::Outcome,
    /// Sample-by-sample difference.
    pub diff: TrajectoryDiff,
    /// Balance ticks whose telemetry differs bit for bit between the two runs.
    pub telemetry_mismatches: usize,
    /// Per-tick instruction counts from the MCU.
    pub counts: TickCounts,
    /// Link counters (host side).
    pub link: LinkCounters,
    /// The MCU's counters at the end.
    pub stats: Stats,
    /// The image's boot banner.
    pub banner: String,
    /// Wall-clock seconds of the PIL run.
    pub wall_s: f64,
    /// Simulated seconds.
    pub sim_s: f64,
}

/// Runs the push of `a` in process and on the emulated MCU, and compares.
pub fn run_pil(a: &crate::push::PushArgs, o: &PilOptions) -> Result<PilRun, String> {
    let d = crate::push::PushArgs::default();
    if a.max_steps != d.max_steps
        || a.replan_every_ticks != d.replan_every_ticks
        || a.swing_candidates_s != d.swing_candidates_s
        || !matches!(a.lookahead, 1 | 2)
    {
        return Err(
            "the image runs the default tuning (one or two footsteps ahead): --no-step, \
             --max-steps, --replan and --swing-candidates are in-process options (host-sim push)"
                .into(),
        );
    }
    let elf = match &o.image {
        Some(p) => p.clone(),
        None if a.lookahead == 2 => build_image(o.board, &["lookahead2"])?,
        None => build_image(o.board, &[])?,
    };
    // The in-process reference runs the same controller build as the image: planner in f64 on
    // the M7, in f32 on the M4F.
    let (mut host, seconds) = crate::push::setup_push(a)?;
    if o.board.plans_in_f32() {
        let mut c = Box::new(Controller::<f32>::new(host.ctrl.tuning));
        host.run_with(&mut *c, seconds)?;
    } else {
        host.run(seconds)?;
    }
    let host_outcome = host.outcome();

    let (mut pil, _) = crate::push::setup_push(a)?;
    let (img, stream) = QemuImage::boot(&elf, o.board, o.transport)?;
    let t0 = Instant::now();
    let client = LinkClient::new(stream, o.inject);
    let mut brain = run_over(&mut pil, client, seconds)?;
    let stats = brain.client.stats()?;
    let wall_s = t0.elapsed().as_secs_f64();
    let pil_outcome = pil.outcome();
    let diff = compare(&host.log, &pil.log);
    let telemetry_mismatches = host
        .log
        .iter()
        .zip(pil.log.iter())
        .filter(|(h, p)| !same_bits(&h.telemetry, &p.telemetry))
        .count();
    Ok(PilRun {
        diff,
        telemetry_mismatches,
        counts: std::mem::take(&mut brain.counts),
        link: brain.client.counters,
        stats,
        banner: img.console().trim().to_string(),
        wall_s,
        sim_s: seconds,
        host,
        host_outcome,
        pil,
        pil_outcome,
    })
}

/// Telemetry equal bit for bit (NaN fields included), compared through its link encoding.
pub fn same_bits(a: &Telemetry, b: &Telemetry) -> bool {
    let enc = |t: &Telemetry| {
        let mut buf = [0u8; MAX_PAYLOAD];
        let r = TickReport {
            telemetry: *t,
            ..TickReport::default()
        };
        let n = pil::encode_tick_report(&r, &mut buf).unwrap_or(0);
        buf[..n].to_vec()
    };
    enc(a) == enc(b)
}

/// Median, 99th percentile and maximum of `v` (zeros for none).
pub fn percentiles(v: &[u32]) -> (u32, u32, u32) {
    let mut s = v.to_vec();
    s.sort_unstable();
    if s.is_empty() {
        return (0, 0, 0);
    }
    let p99 = s[((s.len() - 1) as f64 * 0.99).round() as usize];
    (s[s.len() / 2], p99, s[s.len() - 1])
}
