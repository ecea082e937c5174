//! The processor-in-the-loop link: the firmware's server in process (`Loopback`) and, where QEMU
//! is installed, the real image on the emulated Cortex-M7. Both must reproduce the in-process
//! closed loop bit for bit, and every corrupt or out-of-order request must be rejected.

use firmware::controller::Tuning;
use firmware::mpc::StepPlanner;
use firmware::pil::{self, Request, kind};
use host_sim::pil::{
    Board, Injection, LinkClient, Loopback, QemuImage, Transport, compare, run_over, same_bits,
};
use host_sim::push::{PushArgs, setup_push};

fn args(after_s: f64) -> PushArgs {
    PushArgs {
        after_s,
        ..PushArgs::default()
    }
}

#[test]
fn loopback_link_reproduces_the_in_process_loop_and_rejects_injected_faults() {
    let a = args(0.9);
    let (mut host, seconds) = setup_push(&a).unwrap();
    host.run(seconds).unwrap();
    let (mut pil, _) = setup_push(&a).unwrap();
    let inject = Injection {
        corrupt_every: 7,
        reorder_every: 11,
    };
    let client = LinkClient::new(Loopback::<f64>::new(Tuning::default()), inject);
    let mut brain = run_over(&mut pil, client, seconds).unwrap();
    let stats = brain.client.stats().unwrap();

    let d = compare(&host.log, &pil.log);
    assert_eq!(d.samples, host.log.len());
    assert_eq!(
        (d.com_m, d.pelvis_m, d.feet_m, d.com_estimate_m),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!(d.phase_mismatches, 0);
    assert!(
        host.log
            .iter()
            .zip(&pil.log)
            .all(|(h, p)| same_bits(&h.telemetry, &p.telemetry))
    );
    // The scenario did something: the push made the controller plan a step.
    assert!(pil.outcome().plans > 0, "{:?}", pil.outcome());

    let l = brain.client.counters;
    let requests = (seconds * 5000.0).round() as u64 + (seconds * 400.0).round() as u64 + 1;
    assert_eq!(
        l.requests, requests,
        "one request per tick plus the stats request"
    );
    assert_eq!(l.injected_corrupt, (requests - 1) / 7);
    assert_eq!(l.injected_reorder, (requests - 1) / 11);
    assert_eq!(l.nak_checksum, l.injected_corrupt);
    assert_eq!(l.nak_order, l.injected_reorder);
    assert_eq!(
        stats.rejected as u64,
        l.injected_corrupt + l.injected_reorder
    );
    assert_eq!((l.nak_other, l.bad_replies), (0, 0));
    assert_eq!(stats.balance_ticks as usize, host.log.len());
}

#[test]
fn a_repeated_request_is_answered_from_the_cache_without_running_the_tick_again() {
    let mut lb = Loopback::new(Tuning::default());
    let mut out = [0u8; firmware::link::MAX_FRAME];
    let mut payload = [0u8; firmware::link::MAX_PAYLOAD];
    let n = pil::encode_request(&Request::Stats, &mut payload).unwrap();
    let f = firmware::link::encode(kind::STATS, 40, &payload[..n], &mut out).unwrap();
    use std::io::{Read, Write};
    let read_all = |lb: &mut Loopback| {
        let mut buf = [0u8; 4096];
        let n = lb.read(&mut buf).unwrap_or(0);
        buf[..n].to_vec()
    };
    lb.write_all(&out[..f]).unwrap();
    let first = read_all(&mut lb);
    lb.write_all(&out[..f]).unwrap();
    let again = read_all(&mut lb);
    assert_eq!(first, again, "the cached reply, byte for byte");
    // A frame two ahead is out of order: a NAK naming the expected number 41.
    let f2 = firmware::link::encode(kind::STATS, 42, &payload[..n], &mut out).unwrap();
    lb.write_all(&out[..f2]).unwrap();
    let nak = read_all(&mut lb);
    assert_eq!(nak[2], kind::NAK);
    assert_eq!(u16::from_le_bytes([nak[3], nak[4]]), 41);
    assert_eq!(nak[7], firmware::link::LinkError::OutOfOrder.code());
    // An unknown kind is rejected, not served.
    let f3 = firmware::link::encode(0x55, 41, &[], &mut out).unwrap();
    lb.write_all(&out[..f3]).unwrap();
    let nak = read_all(&mut lb);
    assert_eq!(
        (nak[2], nak[7]),
        (kind::NAK, firmware::link::LinkError::Kind.code())
    );
    // The next request in order is served: one repeat and two rejections so far.
    let f4 = firmware::link::encode(kind::STATS, 41, &payload[..n], &mut out).unwrap();
    lb.write_all(&out[..f4]).unwrap();
    let reply = read_all(&mut lb);
    assert_eq!(reply[2], kind::STATS_REPLY);
    let s = pil::decode_stats(&reply[7..reply.len() - 2]).unwrap();
    assert_eq!((s.repeats, s.rejected), (1, 2));
}

#[test]
fn benchmark_plans_over_the_link_match_the_host_planner() {
    let mut c = LinkClient::new(
        Loopback::<f64>::new(Tuning::default()),
        Injection::default(),
    );
    let mut planner = StepPlanner::<f64>::new();
    for vx in [0.2, 0.5, 0.8] {
        let req = host_sim::plan::PlanArgs {
            vel_mps: [vx, 0.1],
            ..Default::default()
        }
        .request()
        .unwrap();
        let r = c
            .request(&Request::PlanBench {
                req,
                warm: false,
                lookahead: 1,
            })
            .unwrap();
        assert_eq!(r.kind, kind::PLAN_RESULT);
        let rep = pil::decode_plan_report(&r.payload).unwrap();
        let p = planner.plan(&req).unwrap();
        assert_eq!(rep.footstep_m, p.footstep_m);
        assert_eq!(rep.iterations, p.iterations.map(|i| i as u32));
        assert!(rep.optimal);
    }
}

/// QEMU's Cortex-M7 board with the release image over the semihosting FIFOs: the same closed loop
/// through the push and the step, bit for bit.
#[test]
#[ignore = "needs qemu-system-arm (.ci/install-qemu) and the thumbv7em target; CI runs it with --ignored"]
fn qemu_image_reproduces_the_in_process_loop() {
    qemu_run_matches_in_process(Transport::Semihosting, 1.0, 1);
}

/// The same over the emulated UART (byte by byte, the real board's link; a shorter run, as it is
/// ~20× slower).
#[test]
#[ignore = "needs qemu-system-arm (.ci/install-qemu) and the thumbv7em target; CI runs it with --ignored"]
fn qemu_image_over_the_uart_reproduces_the_in_process_loop() {
    qemu_run_matches_in_process(Transport::Uart, 0.4, 0);
}

/// Runs the demo push for `after_s` past its start on the image over `transport`; the run must
/// plan, and take at least `min_steps` steps.
fn qemu_run_matches_in_process(transport: Transport, after_s: f64, min_steps: u32) {
    let a = args(after_s);
    let (mut host, seconds) = setup_push(&a).unwrap();
    host.run(seconds).unwrap();
    let elf = host_sim::pil::build_image(Board::CortexM7, &[]).unwrap();
    let (img, stream) = QemuImage::boot(&elf, Board::CortexM7, transport).unwrap();
    let (mut pil, _) = setup_push(&a).unwrap();
    let inject = Injection {
        corrupt_every: 50,
        reorder_every: 0,
    };
    let mut brain = run_over(&mut pil, LinkClient::new(stream, inject), seconds).unwrap();
    let stats = brain.client.stats().unwrap();
    let d = compare(&host.log, &pil.log);
    assert_eq!((d.com_m, d.pelvis_m, d.feet_m), (0.0, 0.0, 0.0), "{d:?}");
    assert!(
        host.log
            .iter()
            .zip(&pil.log)
            .all(|(h, p)| same_bits(&h.telemetry, &p.telemetry))
    );
    let o = pil.outcome();
    assert!(o.plans > 0 && o.steps >= min_steps, "{o:?}");
    assert_eq!(
        stats.rejected as u64,
        brain.client.counters.injected_corrupt
    );
    assert!(
        img.console().contains("instructions per SysTick tick"),
        "{}",
        img.console()
    );
    // The counts are real: a balance tick is far more work than a servo tick.
    let servo_max = brain.counts.servo.iter().copied().max().unwrap();
    let bal_max = brain
        .counts
        .balance
        .iter()
        .map(|b| b.instructions)
        .max()
        .unwrap();
    assert!(
        servo_max > 100 && bal_max > 50 * servo_max,
        "{servo_max} {bal_max}"
    );
}

/// The M4F image's controller (planner in f32) behind the link is the in-process f32 controller,
/// and it recovers the demo push as the f64 one does.
#[test]
fn f32_planner_controller_over_the_link_matches_in_process_and_recovers() {
    use firmware::controller::Controller;
    let a = args(3.5);
    let (mut host, seconds) = setup_push(&a).unwrap();
    let mut c32 = Box::new(Controller::<f32>::new(Tuning::default()));
    host.run_with(&mut *c32, seconds).unwrap();
    let (mut pil, _) = setup_push(&a).unwrap();
    let client = LinkClient::new(
        Loopback::<f32>::new(Tuning::default()),
        Injection::default(),
    );
    run_over(&mut pil, client, seconds).unwrap();
    let d = compare(&host.log, &pil.log);
    assert_eq!((d.com_m, d.pelvis_m, d.feet_m), (0.0, 0.0, 0.0), "{d:?}");
    let o = host.outcome();
    // Recovered by stepping.
    assert!(o.recovered && o.steps >= 1, "{o:?}");
    // Against the f64 planner: the same steps, the COM within 1 cm and the feet within 3 mm
    // throughout (docs/mcu.md: 8.7 mm and 0.6 mm measured; the COM differed by 1.6 mm before the
    // IK's base was anchored at the estimated pelvis, which took the joint PD's pull toward the
    // IK's own pelvis out of the COM's regulation).
    let (mut f64_run, _) = setup_push(&a).unwrap();
    f64_run.run(seconds).unwrap();
    let d = compare(&f64_run.log, &host.log);
    println!("f32 vs f64 planner: {d:?}");
    assert_eq!(f64_run.outcome().steps, o.steps);
    assert!(
        d.com_m < 0.01 && d.feet_m < 0.003,
        "f32 vs f64 planner: {d:?}"
    );
}
