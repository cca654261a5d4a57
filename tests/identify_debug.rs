use flutterlab::model::{AeroKind, AeroModel, ModelConfig, Profile};
use flutterlab::session::identify::{self as id, Identification, Phase, Rehearsal};
use flutterlab::session::{Acquisition, SimSource};

#[test]
fn debug_session() {
    let truth = Profile::nata2();
    let model = ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62));
    let src = SimSource::new(&truth, model);
    let mut acq = Acquisition::new(Box::new(src));
    let mut s = Identification::new(&truth, 1000.0);
    let mut hand = Rehearsal::new(truth.inertia.m_h_kg);
    let mut t = 0.0;
    let mut last = String::new();
    let mut samples = Vec::new();
    while t < 200.0 && *s.phase() != Phase::Summary {
        t += 0.01;
        samples.clear();
        acq.poll(t, |x| samples.push(*x));
        let cond = id::conditions(&acq.status());
        for x in &samples {
            s.push(x, cond);
        }
        let now = format!("{:?} {:?} {:?}", s.step(), s.phase(), s.progress());
        if now != last {
            eprintln!("{t:.2} {now}");
            last = now;
        }
        if let Phase::Refused { .. } = s.phase() { break; }
        id::service(&mut acq, &mut s, Some(&mut hand), t).unwrap();
    }
}
