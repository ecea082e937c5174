use firmware::controller::Tuning;
use host_sim::closed_loop::{ClosedLoop, PushSpec};
use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let secs = args.first().copied().unwrap_or(3.0);
    let imp = args.get(1).copied().unwrap_or(0.0);
    let heading = args.get(2).copied().unwrap_or(0.0);
    let cfg = PlantConfig::checked_in().unwrap();
    let pushes = if imp > 0.0 { vec![PushSpec::at_pelvis(imp, heading, 1.0, 0.1)] } else { vec![] };
    let ms = args.get(3).copied().unwrap_or(1.0);
    let mut cl = ClosedLoop::new(PRIMUS_URDF, &cfg, Tuning::default(), ms, &pushes).unwrap();
    let r = cl.run(secs);
    println!("{r:?}");
    for s in cl.log.iter().step_by(40) {
        let t = &s.telemetry;
        println!("t {:.2} com {:+.3} {:+.3} {:.3} est {:+.3} {:+.3} {:.3} v {:+.3} {:+.3} pel {:.3} fz {:.0} {:.0} ph {:?} xi {:+.3} {:+.3} kf_f {:+.1} {:+.1} fs {:+.3} {:+.3} ok {} {} feet {:+.3} {:+.3} / {:+.3} {:+.3}",
            s.t, s.com[0], s.com[1], s.com[2], t.com[0], t.com[1], t.com[2], s.com_vel[0], s.com_vel[1], s.pelvis[2], s.foot_fz[0], s.foot_fz[1], t.phase, t.capture_point[0], t.capture_point[1], t.kalman[0][3], t.kalman[1][3], t.footstep[0], t.footstep[1], t.contact_ok, t.ik_ok, s.feet[0][1], s.feet[0][2], s.feet[1][1], s.feet[1][2]);
    }
    println!("{:?}", cl.outcome());
}
