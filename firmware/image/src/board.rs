//! The board: the CMSDK APB UART0 of the MPS2 FPGA images (the PIL link), SysTick as an
//! instruction counter under QEMU's `-icount`, and the painted stack. The only `unsafe` in the
//! image is here: volatile access to memory-mapped registers and to the stack region the linker
//! script bounds.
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
