use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::sim::RigSim;

fn amp(u: f64, h0: f64, dur: f64) -> (f64, flutterlab::sim::Stats) {
    let p = Profile::nata2();
    let mut rig = RigSim::new(
        &p,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
    );
    rig.set_speed(u);
    rig.kick_plunge(h0);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let t_from = dur - 5.0;
    rig.run(dur, |t| {
        if t.t_s >= t_from {
            lo = lo.min(t.h_m);
            hi = hi.max(t.h_m);
        }
    });
    (0.5 * (hi - lo), rig.stats())
}

#[test]
fn explore() {
    for u in [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0] {
        for h0 in [0.004, 0.005, 0.01, 0.02] {
            let (a, s) = amp(u, h0, 30.0);
            println!("U {u} h0 {h0}: amp {:.3} mm  {:?}", a * 1e3, s);
        }
    }
}
