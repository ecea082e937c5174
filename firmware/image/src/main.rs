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

use cortex_m_rt::entry;
use firmware::controller::{Controller, TickClock, Tuning};
use firmware::pil::{Bench, Server, Stopwatch};
use static_cell::StaticCell;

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

struct Clock(board::Counter);

impl TickClock for Clock {
    fn now(&mut self) -> u32 {
        self.0.ticks().wrapping_mul(self.0.per_tick)
    }
}

impl Stopwatch for Clock {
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
    let Some((ctrl, bench, server)) = statics() else {
        halt()
    };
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
    let mut buf = [0u8; firmware::link::MAX_FRAME];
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
/// statics (they are too large for the stack of a small part); `None` if called twice (it is
/// called once, from `main`).
fn statics() -> Option<(
    &'static mut Controller<PlanFloat>,
    &'static mut Bench<PlanFloat>,
    &'static mut Server,
)> {
    static CTRL: StaticCell<Controller<PlanFloat>> = StaticCell::new();
    static BENCH: StaticCell<Bench<PlanFloat>> = StaticCell::new();
    static SERVER: StaticCell<Server> = StaticCell::new();
    /// The default tuning, two footsteps ahead with the `lookahead2` feature.
    #[inline(always)]
    fn tuning() -> Tuning {
        Tuning {
            lookahead: if cfg!(feature = "lookahead2") { 2 } else { 1 },
            ..Tuning::default()
        }
    }
    Some((
        init(&CTRL, || Controller::new(tuning()))?,
        init(&BENCH, Bench::default)?,
        init(&SERVER, Server::new)?,
    ))
}

/// Initialises `cell` with `make()`, out of line so each value's temporaries are this frame's
/// alone.
#[inline(never)]
fn init<T>(cell: &'static StaticCell<T>, make: impl FnOnce() -> T) -> Option<&'static mut T> {
    cell.try_init_with(make)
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
