//! The board: the PIL link (the CMSDK APB UART0 of the MPS2 FPGA images, or semihosting block
//! transfers over two host FIFOs), SysTick as an instruction counter under QEMU's `-icount`, and
//! the painted stack. The only `unsafe` in the image is here: volatile access to memory-mapped
//! registers and to the stack region the linker script bounds, the semihosting calls, the
//! unmangled layout symbol the audit reads and the panic-never handler's undefined symbol.
#![allow(unsafe_code)]

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

/// UART0 of the MPS2 FPGA images (CMSDK APB UART).
const UART0: usize = 0x4000_4000;
const DATA: usize = 0x00;
const STATE: usize = 0x04;
const CTRL: usize = 0x08;
const BAUDDIV: usize = 0x10;
const STATE_TX_FULL: u32 = 1 << 0;
const STATE_RX_FULL: u32 = 1 << 1;
const CTRL_TX_EN: u32 = 1 << 0;
const CTRL_RX_EN: u32 = 1 << 1;

fn reg(offset: usize) -> *mut u32 {
    (UART0 + offset) as *mut u32
}

/// The serial link.
#[derive(Debug)]
pub struct Uart(());

impl Uart {
    /// Enables transmit and receive (the divider is irrelevant under QEMU, but must be ≥ 16).
    pub fn init() -> Uart {
        // SAFETY: UART0's registers are at this address on every MPS2 image; nothing else in the
        // image touches them.
        unsafe {
            reg(BAUDDIV).write_volatile(16);
            reg(CTRL).write_volatile(CTRL_TX_EN | CTRL_RX_EN);
        }
        Uart(())
    }

    /// The next received byte, if one is waiting.
    pub fn try_read(&mut self) -> Option<u8> {
        // SAFETY: as in `init`.
        unsafe {
            if reg(STATE).read_volatile() & STATE_RX_FULL != 0 {
                Some(reg(DATA).read_volatile() as u8)
            } else {
                None
            }
        }
    }

    /// Sends `bytes`, waiting while the transmitter is full.
    pub fn write_all(&mut self, bytes: &[u8]) {
        for b in bytes {
            // SAFETY: as in `init`. The wait is bounded by the UART draining its one-byte buffer.
            unsafe {
                while reg(STATE).read_volatile() & STATE_TX_FULL != 0 {}
                reg(DATA).write_volatile(*b as u32);
            }
        }
    }
}

/// The link's byte transport: the UART (one byte per QEMU event-loop turn, as a real serial line
/// delivers them one at a time) or semihosting block transfers (a whole frame per call).
pub trait Transport {
    /// Waits for received bytes and writes them into `buf`; returns how many (0 if none came).
    fn read_some(&mut self, buf: &mut [u8]) -> usize;
    /// Sends `bytes`.
    fn write_all(&mut self, bytes: &[u8]);
}

impl Transport for Uart {
    fn read_some(&mut self, buf: &mut [u8]) -> usize {
        match (buf.first_mut(), self.try_read()) {
            (Some(slot), Some(b)) => {
                *slot = b;
                1
            }
            _ => 0,
        }
    }
    fn write_all(&mut self, bytes: &[u8]) {
        Uart::write_all(self, bytes)
    }
}

/// The host FIFOs of the semihosting link, relative to QEMU's working directory (`host-sim`
/// creates them there; NUL-terminated for `SYS_OPEN`).
const TO_MCU: &[u8] = b"pil.to-mcu\0";
const FROM_MCU: &[u8] = b"pil.from-mcu\0";

/// The link over semihosting `SYS_READ` / `SYS_WRITE` on two host FIFOs: a frame moves in one
/// call instead of one QEMU event-loop turn per byte. Only under QEMU (or a debugger): on a bare
/// board the `bkpt` of a semihosting call would stop the core.
#[derive(Debug)]
pub struct HostFifos {
    rx: usize,
    tx: usize,
}

fn sh_open(name: &[u8], mode: usize) -> Option<usize> {
    // SAFETY: SYS_OPEN reads `name.len() - 1` bytes of a NUL-terminated name we own.
    let fd = unsafe {
        cortex_m_semihosting::syscall!(OPEN, name.as_ptr(), mode, name.len().saturating_sub(1))
    };
    (fd as isize >= 0).then_some(fd)
}

impl HostFifos {
    /// Opens the FIFOs if the host made them (receive first: the host creates both before it
    /// starts QEMU), else `None` (the UART is the link).
    pub fn open() -> Option<HostFifos> {
        use cortex_m_semihosting::nr::open;
        let rx = sh_open(TO_MCU, open::R_BINARY)?;
        let tx = sh_open(FROM_MCU, open::W_TRUNC_BINARY)?;
        Some(HostFifos { rx, tx })
    }
}

impl Transport for HostFifos {
    fn read_some(&mut self, buf: &mut [u8]) -> usize {
        // SAFETY: SYS_READ writes at most `buf.len()` bytes into `buf`, and returns how many of
        // them it did not write (one host `read`, which blocks until the host sends).
        let left =
            unsafe { cortex_m_semihosting::syscall!(READ, self.rx, buf.as_mut_ptr(), buf.len()) };
        buf.len().saturating_sub(left)
    }
    fn write_all(&mut self, mut bytes: &[u8]) {
        // Bounded: each call writes at least one byte or fails (the loop then stops).
        while !bytes.is_empty() {
            // SAFETY: SYS_WRITE reads `bytes.len()` bytes of `bytes`; it returns how many it did
            // not write.
            let left = unsafe {
                cortex_m_semihosting::syscall!(WRITE, self.tx, bytes.as_ptr(), bytes.len())
            };
            if left == 0 || left >= bytes.len() {
                return;
            }
            bytes = bytes.get(bytes.len() - left..).unwrap_or(&[]);
        }
    }
}

/// SysTick as a free-running counter, extended to 32 bits in software and scaled to instructions
/// by a boot-time calibration against a loop of known length.
#[allow(missing_debug_implementations)]
pub struct Counter {
    /// Owned so nothing else reconfigures it; only read through `SYST::get_current`.
    _syst: SYST,
    last: u32,
    ticks: u32,
    /// Instructions per SysTick tick (QEMU `-icount shift=0` and a 25 MHz SysTick: 40).
    pub per_tick: u32,
}

const RELOAD: u32 = 0x00FF_FFFF;

impl Counter {
    /// Starts SysTick on the core clock and calibrates it.
    pub fn new(mut syst: SYST) -> Counter {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_counter();
        let mut c = Counter {
            _syst: syst,
            last: SYST::get_current(),
            ticks: 0,
            per_tick: 1,
        };
        c.per_tick = c.calibrate();
        c
    }

    /// SysTick ticks since start (wrapping); must be read at least every 2²⁴ ticks.
    pub fn ticks(&mut self) -> u32 {
        let now = SYST::get_current();
        // SysTick counts down.
        let elapsed = self.last.wrapping_sub(now) & RELOAD;
        self.last = now;
        self.ticks = self.ticks.wrapping_add(elapsed);
        self.ticks
    }

    /// Times 2 × 200 000 instructions of a `subs`/`bne` loop; returns instructions per tick.
    fn calibrate(&mut self) -> u32 {
        const LOOPS: u32 = 200_000;
        let t0 = self.ticks();
        // SAFETY: a register-only countdown loop.
        unsafe {
            core::arch::asm!(
                "2:",
                "subs {n}, {n}, #1",
                "bne 2b",
                n = inout(reg) LOOPS => _,
                options(nomem, nostack),
            );
        }
        let dt = self.ticks().wrapping_sub(t0).max(1);
        ((2 * LOOPS + dt / 2) / dt).max(1)
    }
}

/// The painted stack: every free word below the stack pointer at start-up holds [`PAINT`].
const PAINT: u32 = 0xCCCC_CCCC;

unsafe extern "C" {
    /// End of .bss/.uninit: the lowest address the stack may grow to (cortex-m-rt's link.x).
    static mut __sheap: u32;
    /// Initial stack pointer: the top of RAM (cortex-m-rt's link.x).
    static mut _stack_start: u32;
}

fn stack_bounds() -> (*mut u32, *mut u32) {
    (&raw mut __sheap, &raw mut _stack_start)
}

/// Stack bytes available (top of RAM down to the end of the statics).
pub fn stack_size() -> u32 {
    let (lo, hi) = stack_bounds();
    (hi as usize - lo as usize) as u32
}

/// Paints the free stack, leaving 64 bytes below the current stack pointer alone (this leaf
/// function's own frame); those bytes then count as used, so the mark over-states by ≤ 64 B.
pub fn paint_stack() {
    let (lo, _) = stack_bounds();
    let sp = cortex_m::register::msp::read() as usize - 64;
    let mut p = lo;
    while (p as usize) < sp {
        // SAFETY: [__sheap, sp − 64) is RAM that no static occupies and the stack has not
        // reached; the loop is bounded by the RAM size.
        unsafe {
            p.write_volatile(PAINT);
            p = p.add(1);
        }
    }
}

/// Deepest stack use so far (bytes), from the lowest word no longer holding the paint.
pub fn stack_high_water() -> u32 {
    let (lo, hi) = stack_bounds();
    let mut p = lo;
    while p < hi {
        // SAFETY: within the stack region, read only.
        if unsafe { p.read_volatile() } != PAINT {
            break;
        }
        // SAFETY: stays within [lo, hi].
        p = unsafe { p.add(1) };
    }
    (hi as usize - p as usize) as u32
}

/// The controller's parts' sizes on this target, kept in the image for the memory audit (which
/// reads this symbol from the ELF; names: `firmware::controller::MEMORY_MAP`). Unmangled, so
/// the audit finds it by name.
#[used]
#[unsafe(no_mangle)]
static CONTROLLER_LAYOUT: [u32; 12] = {
    let mut out = [0u32; 12];
    let mut i = 0;
    while i < 12 {
        out[i] = firmware::controller::memory_map::<crate::PlanFloat>()[i].1 as u32;
        i += 1;
    }
    out
};

/// With `--features panic-never`: a panic handler that refers to a symbol that does not exist,
/// so a release image that links proves no panicking branch is reachable.
#[cfg(feature = "panic-never")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    unsafe extern "Rust" {
        /// Deliberately undefined: any reachable panic makes the link fail with this name.
        #[link_name = "\n\nerror: a panicking branch is linked into the release image (see firmware-image's panic-never feature)\n\n"]
        fn panic_is_reachable() -> !;
    }
    // SAFETY: never executed in a successful link; the symbol does not exist.
    unsafe { panic_is_reachable() }
}
