//! Demonstration 2 of issue 24 through the emulator: the NATA II simulator with its flap behind
//! a pseudo-terminal dropping 0.2 % of its frames; the host's acquisition steps an LQR design
//! (`control design --speed 12 --r 1000`) on every sample it receives and sends each command
//! over the link. From the 13 m/s LCO (about 16 mm, PHYSICS.md's sweep), arming brings the
//! plunge amplitude under 0.5 mm within 5 s, the flap within its deflection and rate limits.
//! The loop steps on the link's reader thread (its deadline widened for a loaded test
//! machine: tests/emulated_support); the link's real latency is printed.

mod emulated_support;

use emulated_support::Emulated;
use flutterlab::model::{AeroKind, AeroModel, Axis, Profile};
use flutterlab::rig::emulator::{EmulatorConfig, Faults};
use flutterlab::session::arming::Phase;
use flutterlab::session::control_analysis::{self as ca, DesignSpec, Method};
use flutterlab::session::source::Control;
use flutterlab::sim::{Channel, Sample};
use std::time::{Duration, Instant};

/// Half the peak-to-peak plunge of the samples in `[from, to)`, m.
fn half_p2p(s: &[Sample], from: f64, to: f64) -> f64 {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in s.iter().filter(|x| x.t_s >= from && x.t_s < to) {
        let h = x.get(Channel::Plunge);
        lo = lo.min(h);
        hi = hi.max(h);
    }
    0.5 * (hi - lo)
}

#[test]
fn demonstration_2_over_the_emulator_with_dropped_frames_suppresses_the_13_m_s_lco() {
    let p = Profile::nata2_flap();
    let flap = p.flap.clone().unwrap();
    let aero = AeroModel::new(AeroKind::Section62);
    let design = ca::design(
        &p,
        &DesignSpec {
            speed_m_s: 12.0,
            aero,
            // `control design`'s weights but r = 1000: the default r = 100 holds the flap at
            // its 15 deg limit for about 1 s from the 16 mm LCO (simulate --controller:
            // saturated_s 0.996), and the armed loop's safety disarms after 0.5 s of it, as
            // it must; r = 1000 saturates for 0.29 s and suppresses the LCO within 2 s.
            method: Method::Lqr {
                q: [1e6, 2500.0, 1e4, 25.0],
                r: 1000.0,
            },
            gust_feedforward: false,
            loop_delay_s: ca::DEFAULT_LOOP_DELAY_S,
            sniffer_lead_s: 0.0,
            provenance: Default::default(),
        },
    )
    .expect("the LQR design at 12 m/s");

    let cfg = EmulatorConfig {
        faults: Faults {
            drop_rate: 0.002,
            seed: 24,
            ..Faults::default()
        },
        ..EmulatorConfig::default()
    };
    let mut run = Emulated::start(&p, cfg, design.file.build_loop().unwrap(), "demo2");
    // The wind on at 13 m/s and a kick near the LCO's amplitude: the LCO in a few seconds.
    run.acq
        .apply(Control::SetSpeed(13.0))
        .expect("the device sets the speed");
    run.acq
        .apply(Control::Kick {
            axis: Axis::Plunge,
            size: 0.016,
        })
        .expect("the device kicks");
    run.poll_until(Duration::from_secs(12));
    let t_end = run.samples.last().expect("samples").t_s;
    let lco = half_p2p(&run.samples, t_end - 3.0, t_end);
    assert!(
        (lco - 16.13e-3).abs() < 1.0e-3,
        "the 13 m/s LCO through the emulator: {:.3} mm",
        lco * 1e3
    );
    run.acq
        .request_arm()
        .expect("the preconditions hold over the link");
    let mut armed_at = None;
    let mut flap_max: f64 = 0.0;
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        run.poll();
        let st = run.acq.arming_status().unwrap();
        assert!(
            st.last_disarm.is_none(),
            "disarmed: {:?} (link {:?})",
            st.last_disarm,
            run.acq.link_stats()
        );
        if armed_at.is_none() && matches!(st.phase, Phase::Armed { .. }) {
            armed_at = run.samples.last().map(|s| s.t_s);
        }
        if let Some(a) = armed_at {
            flap_max = flap_max.max(
                run.samples
                    .iter()
                    .rev()
                    .take_while(|s| s.t_s >= a)
                    .map(|s| s.get(Channel::Flap).abs())
                    .fold(0.0, f64::max),
            );
            if run.samples.last().unwrap().t_s > a + 6.0 {
                break;
            }
        }
    }
    let armed_at = armed_at.expect("armed through the flap check");
    // The first time from which every 1 s window's amplitude stays under 0.5 mm.
    let end = run.samples.last().unwrap().t_s;
    let mut settled = None;
    let mut t = armed_at;
    while t + 1.0 <= end {
        if half_p2p(&run.samples, t, t + 1.0) < 0.5e-3 {
            settled.get_or_insert(t);
        } else {
            settled = None;
        }
        t += 0.05;
    }
    // The flap's rate from the encoder over 5 ms (consecutive samples only: none lost
    // between), within the rate limit and the encoder's resolution over that span.
    let armed: Vec<&Sample> = run.samples.iter().filter(|s| s.t_s >= armed_at).collect();
    let rate_max = armed
        .windows(6)
        .filter(|w| (w[5].t_s - w[0].t_s - 0.005).abs() < 1e-6)
        .map(|w| (w[5].get(Channel::Flap) - w[0].get(Channel::Flap)).abs() / 0.005)
        .fold(0.0, f64::max);
    let stats = run.acq.link_stats().unwrap();
    let lat = stats.loop_latency;
    let after = half_p2p(&run.samples, armed_at + 4.0, armed_at + 5.0);
    eprintln!(
        "through the emulator (0.2 % frames dropped: {} samples lost in {} gaps): LCO {:.3} mm \
         before arming; under 0.5 mm from {} s after arming, {:.4} mm over 4-5 s; flap max \
         {:.2} deg (limit {:.1}), rate {:.1} deg/s over 5 ms (limit {:.1}); {} flap commands sent, {} dropped; host loop latency mean \
         {:.0} us, p99 {:.0} us, max {:.0} us",
        stats.samples_lost,
        stats.gaps,
        lco * 1e3,
        settled.map_or("never".to_string(), |s| format!("{:.2}", s - armed_at)),
        after * 1e3,
        flap_max.to_degrees(),
        flap.deflection_limit_rad.to_degrees(),
        rate_max.to_degrees(),
        flap.rate_limit_rad_s.to_degrees(),
        stats.flap_commands_sent,
        stats.commands_dropped,
        lat.mean_us,
        lat.p99_us,
        lat.max_us
    );
    assert!(stats.samples_lost > 0, "the emulator dropped no frames");
    let settled = settled.expect("the plunge amplitude must fall under 0.5 mm");
    assert!(
        settled - armed_at <= 5.0,
        "under 0.5 mm only {} s after arming",
        settled - armed_at
    );
    assert!(after < 0.5e-3, "{after}");
    // The encoder's reading of the flap stays within the deflection limit (and a count).
    assert!(
        flap_max <= flap.deflection_limit_rad + flap.encoder_rad_per_count,
        "{flap_max}"
    );
    assert!(
        rate_max <= flap.rate_limit_rad_s + 2.0 * flap.encoder_rad_per_count / 0.005,
        "flap rate {rate_max} rad/s"
    );
    run.finish();
}
