//! The armed loop on the rig link runs apart from the console: the link's reader thread steps
//! it on each sample as the sample arrives and queues its command at once, whether or not the
//! console polls (a frame being drawn, a recording being written). Over the emulator's
//! pseudo-terminal, a console that stops polling for 0.4 s still sees every sample of that
//! time answered by a command, each stamped from the sample's own arrival.

mod emulated_support;

use emulated_support::Emulated;
use flutterlab::control::file::ControllerFile;
use flutterlab::model::Profile;
use flutterlab::rig::emulator::EmulatorConfig;
use flutterlab::session::arming::Phase;
use std::time::Duration;

fn rate_feedback() -> String {
    "kind = \"rate-feedback\"\nsample_rate_hz = 1000.0\ndesign_speed_m_s = 12.0\n\
     [limits]\ndeflection_rad = 0.2\nrate_rad_s = 6.0\n\
     [rate_feedback]\nk_alpha_dot_s = 0.0\nk_h_dot_rad_s_per_m = 0.2\ncutoff_hz = 25.0\n"
        .to_string()
}

#[test]
fn the_loop_on_the_link_answers_every_sample_while_the_console_does_not_poll() {
    let p = Profile::nata2_flap();
    let file = ControllerFile::parse(&rate_feedback()).unwrap();
    let mut run = Emulated::start(
        &p,
        EmulatorConfig::default(),
        file.build_loop().unwrap(),
        "liveloop",
    );
    assert!(
        run.acq.loop_on_source(),
        "the rig link steps the loop itself"
    );
    run.poll_until(Duration::from_millis(600));
    run.acq.request_arm().expect("the preconditions hold");
    while run.elapsed() < Duration::from_secs(20) {
        run.poll();
        if matches!(run.acq.arming_status().unwrap().phase, Phase::Armed { .. }) {
            break;
        }
    }
    assert!(
        matches!(run.acq.arming_status().unwrap().phase, Phase::Armed { .. }),
        "{:?}",
        run.acq.arming_status()
    );
    let steps = |run: &Emulated| run.acq.with_arming(|a| a.steps()).unwrap();
    let sent = |run: &Emulated| run.acq.link_stats().unwrap().flap_commands_sent;
    let (steps0, sent0) = (steps(&run), sent(&run));
    let samples0 = run.acq.link_stats().unwrap().samples;
    // The console busy elsewhere: no poll for 0.4 s.
    std::thread::sleep(Duration::from_millis(400));
    let (steps1, sent1) = (steps(&run), sent(&run));
    let samples1 = run.acq.link_stats().unwrap().samples;
    let arrived = samples1 - samples0;
    println!(
        "without a poll for 0.4 s: {arrived} samples arrived, {} steps, {} flap commands sent",
        steps1 - steps0,
        sent1 - sent0
    );
    assert!(arrived > 100, "samples kept coming: {arrived}");
    // Every sample that arrived was stepped and answered (the window's edges may differ by
    // a read's worth of samples).
    let stepped = (steps1 - steps0) as i64;
    assert!(
        (stepped - arrived as i64).abs() <= 16,
        "{stepped} steps for {arrived} samples"
    );
    let answered = (sent1 - sent0) as i64;
    assert!(
        (answered - arrived as i64).abs() <= 16,
        "{answered} commands for {arrived} samples"
    );
    // The latency measured is each sample's own (read to queued), not a poll's: far below
    // the 0.4 s the console was away.
    let t = run.acq.with_arming(|a| a.timing()).unwrap();
    assert!(t.steps >= 50 && t.max_s < 0.2, "{t:?}");
    let l = run.acq.link_stats().unwrap().loop_latency;
    println!(
        "loop step mean {:.0} us, max {:.0} us; port to port {l:?}",
        t.mean_s * 1e6,
        t.max_s * 1e6
    );
    // The console catches up: the loop is still armed, and every sample reaches it.
    run.poll();
    assert!(matches!(
        run.acq.arming_status().unwrap().phase,
        Phase::Armed { .. }
    ));
    run.acq.disarm();
    run.finish();
}

/// `bench --rig-latency`'s armed loop: the console's path over the emulator (a faulty link
/// here), each sample read stepped and answered by a command written by the reader thread.
/// Its figures are the machine's (the bench prints them); what the test holds is the
/// accounting, and that a loop that did not hold armed says why.
#[test]
fn the_armed_loop_bench_steps_and_answers_every_sample_it_reads() {
    use flutterlab::model::{AeroKind, AeroModel, ModelConfig};
    use flutterlab::rig::emulator::Faults;
    let p = Profile::nata2_flap();
    let faults = Faults {
        drop_rate: 0.002,
        corrupt_rate: 0.01,
        seed: 7,
        ..Faults::default()
    };
    let b = flutterlab::session::live_bench::armed_over_emulator(
        &p,
        ModelConfig::nonlinear(AeroModel::new(AeroKind::Section62)),
        1.0,
        faults,
    )
    .expect("the bench runs");
    println!("{b:?}");
    assert!(b.samples > 100, "{b:?}");
    // The two counters are read a moment apart while the reader thread runs: a sample or
    // two may lie between them.
    assert!(
        b.steps.abs_diff(b.samples) <= 2,
        "every sample read is stepped: {b:?}"
    );
    assert!(
        b.commands_sent.abs_diff(b.steps) <= 2,
        "every step answered: {b:?}"
    );
    assert!(b.port_to_port.count > 0 && b.port_to_port.mean_us > 0.0);
    // The reader thread asked for real-time priority: it says what it got, or why not.
    assert!(
        b.reader_priority.starts_with("real-time (SCHED_FIFO")
            || b.reader_priority.starts_with("normal"),
        "{}",
        b.reader_priority
    );
    if let Some(r) = &b.disarmed {
        assert!(r.contains("missed deadlines"), "{r}");
    }
}
