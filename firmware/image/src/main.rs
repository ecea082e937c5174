//! The controller firmware as an MCU image: boots with cortex-m-rt, keeps the controller in a
//! static, and serves the processor-in-the-loop link on UART0 (see `firmware::pil`): every request
//! is one tick's HAL traffic from the host's plant, answered with the controller's valve commands
//! or telemetry and the tick's instruction count.
//!
//! Build and run: `cargo run --release` in this directory (QEMU mps2-an500, Cortex-M7); the host
//! side is `host-sim pil`. The panic handler lives only here; with `--features panic-never` it
//! refers to a symbol that does not exist, so a release image that links proves no panicking path
//! is reachable.
#![no_std]
#![no_main]

mod board;

use core::mem::MaybeUninit;
use cortex_m_rt::entry;
use firmware::controller::{Controller, Tuning};
use firmware::pil::{Bench, Server, Stopwatch};

/// Which part's memory layout this image was linked for.
#[cfg(not(feature = "part-f405"))]
const PART: &str = "STM32H743-class Cortex-M7 (2 MB flash, 512 KB RAM), planner in f64";
#[cfg(feature = "part-f405")]
const PART: &str = "STM32F405-class Cortex-M4F (1 MB flash, 128 KB RAM), planner in f32";

/// The PR-MPC planner's precision: f64 where the FPU has it (M7), f32 on the M4F (the
/// capture-point form is accurate in f32; soft-float f64 would take ~5 M instructions a plan).
#[cfg(not(feature = "part-f405"))]
type PlanFloat = f64;
#[cfg(feature = "part-f405")]
type PlanFloat = f32;

/// The controller's parts' sizes on this target, kept in the image for the memory audit (which
/// reads this symbol from the ELF; names: `firmware::controller::MEMORY_MAP`).
#[allow(unsafe_code)]
#[used]
#[unsafe(no_mangle)]
static CONTROLLER_LAYOUT: [u32; 12] = {
    let mut out = [0u32; 12];
    let mut i = 0;
    while i < 12 {
        out[i] = firmware::controller::memory_map::<PlanFloat>()[i].1 as u32;
        i += 1;
    }
    out
};

struct Clock(board::Counter);

impl Stopwatch for Clock {
    fn now(&mut self) -> u32 {
        self.0.ticks().wrapping_mul(self.0.per_tick)
    }
    fn stack_high_water(&mut self) -> u32 {
        board::stack_high_water()
    }
}

#[entry]
fn main() -> ! {
    board::paint_stack();
    let Some(cp) = cortex_m::Peripherals::take() else {
        halt()
    };
    let mut clock = Clock(board::Counter::new(cp.SYST));
    // The UART is always set up; the semihosting FIFOs replace it when the host made them.
    let mut uart = board::Uart::init();
    let (ctrl, bench, server) = statics();
    // Start-up (constructing the statics) and the tick loop have separate stack figures: the
    // loop's high-water mark, reported over the link, is measured from a fresh paint.
    let init_stack = board::stack_high_water();
    board::paint_stack();
    cortex_m_semihosting::hprintln!(
        "firmware-image: {}; stack {} bytes (start-up used {}); {} instructions per SysTick tick",
        PART,
        board::stack_size(),
        init_stack,
        clock.0.per_tick
    );
    match board::HostFifos::open() {
        Some(mut fifos) => serve(&mut fifos, ctrl, bench, server, &mut clock),
        None => serve(&mut uart, ctrl, bench, server, &mut clock),
    }
}

/// Answers requests from `link` for ever.
fn serve(
    link: &mut impl board::Transport,
    ctrl: &mut Controller<PlanFloat>,
    bench: &mut Bench<PlanFloat>,
    server: &mut Server,
    clock: &mut Clock,
) -> ! {
    let mut buf = [0u8; hal::link::MAX_FRAME];
    loop {
        let n = link.read_some(&mut buf).min(buf.len());
        for &b in &buf[..n] {
            if let Some(reply) = server.on_byte(b, ctrl, bench, clock) {
                link.write_all(reply);
            }
        }
    }
}

/// The controller, the audit's benchmark planner and the link server, constructed at start-up in
/// statics (they are too large for the stack of a small part).
#[allow(unsafe_code)]
// `&mut *(&raw mut S)` is the 2024 edition's way to a `static mut` reference (`&mut S` is refused).
#[allow(clippy::deref_addrof)]
fn statics() -> (
    &'static mut Controller<PlanFloat>,
    &'static mut Bench<PlanFloat>,
    &'static mut Server,
) {
    static mut CTRL: MaybeUninit<Controller<PlanFloat>> = MaybeUninit::uninit();
    /// The default tuning, two footsteps ahead with the `lookahead2` feature.
    #[inline(always)]
    fn tuning() -> Tuning {
        Tuning {
            lookahead: if cfg!(feature = "lookahead2") { 2 } else { 1 },
            ..Tuning::default()
        }
    }
    static mut BENCH: MaybeUninit<Bench<PlanFloat>> = MaybeUninit::uninit();
    static mut SERVER: Server = Server::new();
    // SAFETY: called once, from `main`, before any interrupt is enabled (none is); each static
    // is written before the reference to it is made and never aliased afterwards.
    unsafe {
        (
            init(&mut *(&raw mut CTRL), || Controller::new(tuning())),
            init(&mut *(&raw mut BENCH), Bench::default),
            &mut *(&raw mut SERVER),
        )
    }
}

/// Writes `make()` into `slot`, out of line so each value's temporaries are this frame's alone.
#[inline(never)]
fn init<T>(slot: &'static mut MaybeUninit<T>, make: impl FnOnce() -> T) -> &'static mut T {
    slot.write(make())
}

fn halt() -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[cfg(not(feature = "panic-never"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    // Valves are centred by the hardware watchdog on a real board; here, stop and tell QEMU.
    cortex_m_semihosting::debug::exit(cortex_m_semihosting::debug::EXIT_FAILURE);
    halt()
}

#[cfg(feature = "panic-never")]
#[panic_handler]
#[allow(unsafe_code)]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    unsafe extern "Rust" {
        /// Deliberately undefined: any reachable panic makes the link fail with this name.
        #[link_name = "\n\nerror: a panicking branch is linked into the release image (see firmware-image's panic-never feature)\n\n"]
        fn panic_is_reachable() -> !;
    }
    // SAFETY: never executed in a successful link; the symbol does not exist.
    unsafe { panic_is_reachable() }
}
