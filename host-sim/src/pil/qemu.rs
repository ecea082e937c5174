//! The emulated MCU: building the firmware image, booting it on QEMU and the byte transports
//! to it (UART0 on a Unix socket, or semihosting FIFOs).

use super::PilError;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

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
pub fn build_image(board: Board, extra_features: &[&str]) -> Result<PathBuf, PilError> {
    build_image_with(board, extra_features, false)
}

/// [`build_image`], optionally with `-Z emit-stack-sizes` (a `.stack_sizes` section per function;
/// unstable, enabled on the stable toolchain with `RUSTC_BOOTSTRAP=1`). Each variant has its own
/// target folder under `target/image/`.
pub fn build_image_with(
    board: Board,
    extra_features: &[&str],
    stack_sizes: bool,
) -> Result<PathBuf, PilError> {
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
        .map_err(PilError::io("running cargo for the image"))?;
    if !status.success() {
        return Err(PilError::Build {
            board: board_name,
            features: features.iter().map(|f| f.to_string()).collect(),
            status,
        });
    }
    Ok(target_dir.join("thumbv7em-none-eabihf/release/firmware-image"))
}

/// The byte transport between this process and the image on QEMU.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// Semihosting block transfers over two host FIFOs: a frame per call (the default; see the
    /// docs/profile.md for the measured speed-up).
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
    ) -> Result<FifoLink, PilError> {
        use nix::fcntl::{FcntlArg, OFlag, fcntl};
        use nix::sys::stat::Mode;
        use std::os::unix::fs::OpenOptionsExt;
        let (to, from) = (dir.join("pil.to-mcu"), dir.join("pil.from-mcu"));
        for p in [&to, &from] {
            nix::unistd::mkfifo(p, Mode::S_IRUSR | Mode::S_IWUSR)
                .map_err(|e| PilError::io(format!("mkfifo {}", p.display()))(e.into()))?;
        }
        // Read-write: on Linux opening a FIFO so never waits for the other end.
        let tx = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&to)
            .map_err(PilError::io(to.display()))?;
        // Read-only, opened non-blocking (no writer yet), then switched to blocking reads.
        let mut rx_file = std::fs::OpenOptions::new()
            .read(true)
            .custom_flags(OFlag::O_NONBLOCK.bits())
            .open(&from)
            .map_err(PilError::io(from.display()))?;
        fcntl(&rx_file, FcntlArg::F_SETFL(OFlag::empty()))
            .map_err(|e| PilError::io("fcntl")(e.into()))?;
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
    ) -> Result<(QemuImage, Link), PilError> {
        use std::os::unix::net::UnixListener;
        let elf = elf
            .canonicalize()
            .map_err(PilError::io(format!("no image at {}", elf.display())))?;
        static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("pil-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(PilError::io(dir.display()))?;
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
                let l = UnixListener::bind(&socket).map_err(PilError::io(socket.display()))?;
                l.set_nonblocking(true).map_err(PilError::io("socket"))?;
                HostEnd::Uart(l)
            }
            Transport::Semihosting => HostEnd::Fifos(FifoLink::create(&dir, stop.clone())?),
        };
        let (machine, cpu) = board.qemu_machine();
        let qemu = qemu_binary();
        let console = dir.join("console");
        let out = std::fs::File::create(&console).map_err(PilError::io(console.display()))?;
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
            .map_err(PilError::io(format!(
                "starting {} (install it with .ci/install-qemu, or set QEMU_SYSTEM_ARM)",
                qemu.display()
            )))?;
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
                        return Err(PilError::Qemu(format!(
                            "exited ({st}) before connecting: {err}"
                        )));
                    }
                    if start.elapsed() > Duration::from_secs(20) {
                        return Err(PilError::Qemu(
                            "did not connect to the link within 20 s".into(),
                        ));
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(e) => return Err(PilError::io("socket accept")(e)),
            }
        };
        stream
            .set_nonblocking(false)
            .and_then(|_| stream.set_read_timeout(Some(Duration::from_millis(200))))
            .map_err(PilError::io("socket"))?;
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
