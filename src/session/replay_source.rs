//! A recording as a console source: play, pause, rate 0.25x to 8x, seek; its markers and the
//! other events drawn on the traces (kicks, speed set points, ...).

use super::source::{
    Control, ControlError, Health, Source, SourceKind, SourceMarker, SourceStatus,
};
use crate::model::Profile;
use crate::record::{Event, Mark, RecordError, Recording};
use crate::sim::{Calibration, N_CHANNELS, Sample};
use std::collections::HashMap;
use std::path::Path;

/// After a seek, this much signal before the new position is shown again, s.
pub const BACKFILL_S: f64 = 60.0;
/// Playback rates a replay takes (`<` and `>` step through [`REPLAY_RATES`]).
pub const REPLAY_RATE_MIN: f64 = 0.25;
pub const REPLAY_RATE_MAX: f64 = 8.0;
pub const REPLAY_RATES: [f64; 6] = [REPLAY_RATE_MIN, 0.5, 1.0, 2.0, 4.0, REPLAY_RATE_MAX];

/// A recording's samples held compactly: times and counts (40 bytes a sample, 144 MB for an
/// hour at 1 kHz, against 374 MB as [`Sample`]s); values are recomputed from the calibration,
/// bit-exact, and the rare sample whose values are not the calibration's keeps its own.
struct SampleStore {
    cal: Calibration,
    t: Vec<f64>,
    counts: Vec<[i32; N_CHANNELS]>,
    own_values: HashMap<usize, [f64; N_CHANNELS]>,
}

impl SampleStore {
    fn new(cal: Calibration, capacity: usize) -> SampleStore {
        SampleStore {
            cal,
            t: Vec::with_capacity(capacity),
            counts: Vec::with_capacity(capacity),
            own_values: HashMap::new(),
        }
    }

    fn push(&mut self, s: &Sample) {
        if self.cal.values(&s.counts).map(f64::to_bits) != s.values.map(f64::to_bits) {
            self.own_values.insert(self.t.len(), s.values);
        }
        self.t.push(s.t_s);
        self.counts.push(s.counts);
    }

    fn len(&self) -> usize {
        self.t.len()
    }

    fn get(&self, i: usize) -> Sample {
        let counts = self.counts[i];
        Sample {
            t_s: self.t[i],
            counts,
            values: self
                .own_values
                .get(&i)
                .copied()
                .unwrap_or_else(|| self.cal.values(&counts)),
        }
    }

    /// Appends samples `range` to `out`.
    fn copy_to(&self, range: std::ops::Range<usize>, out: &mut Vec<Sample>) {
        out.extend(range.map(|i| self.get(i)));
    }
}

pub struct ReplaySource {
    samples: SampleStore,
    profile: Profile,
    name: String,
    model: String,
    markers: Vec<SourceMarker>,
    marks: Vec<Mark>,
    rate_hz: f64,
    t_first: f64,
    duration_s: f64,
    /// Playback position since the first sample, s.
    position_s: f64,
    next: usize,
    playing: bool,
    rate: f64,
    last_now_s: Option<f64>,
    backfill: bool,
    /// For a file cut short: the note that says so, told once.
    incomplete_note: Option<String>,
}

impl ReplaySource {
    /// Opens a recording (a truncated one is shown up to where it stops). Errors name the file.
    pub fn open(path: &Path) -> Result<ReplaySource, RecordError> {
        let rec = match Recording::open(path) {
            Ok(r) => r,
            Err(first) => Recording::open_partial(path).map_err(|_| first)?,
        };
        Self::from_recording(rec)
    }

    /// A replay of a recording already read (a truncated one is shown up to where it stops).
    pub fn from_recording(rec: Recording) -> Result<ReplaySource, RecordError> {
        let path = rec.path().to_path_buf();
        let path = path.as_path();
        let profile = rec.profile()?;
        let cal = rec
            .calibration()
            .unwrap_or_else(|| Calibration::from_profile(&profile));
        let mut samples = SampleStore::new(cal, rec.sample_count() as usize);
        for s in rec.samples() {
            samples.push(&s?);
        }
        if samples.len() == 0 {
            return Err(RecordError::BadData {
                path: path.to_path_buf(),
                place: "/samples".into(),
                message: "the recording has no samples".into(),
            });
        }
        let model = rec
            .events()
            .iter()
            .find_map(|e| match &e.event {
                Event::ModelChanged { model } => Some(model.aero.label()),
                _ => None,
            })
            .unwrap_or_else(|| "recorded".to_string());
        let markers = rec
            .markers()
            .into_iter()
            .map(|m| SourceMarker {
                t_s: m.t_s,
                note: m.note,
            })
            .collect();
        let marks = rec.marks();
        let t_first = samples.t[0];
        let duration_s = samples.t[samples.len() - 1] - t_first;
        let rate_hz = if duration_s > 0.0 {
            (samples.len() - 1) as f64 / duration_s
        } else {
            profile.rig.sample_rate_hz
        };
        let mut name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string());
        let incomplete_note = rec.truncation().map(|t| {
            name.push_str(" (incomplete)");
            format!(
                "the recording is incomplete ({t}): shown up to where it stops; `flutterlab \
                 recover` makes it whole"
            )
        });
        Ok(ReplaySource {
            samples,
            name,
            profile,
            model,
            markers,
            marks,
            rate_hz,
            t_first,
            duration_s,
            position_s: 0.0,
            next: 0,
            playing: true,
            rate: 1.0,
            last_now_s: None,
            backfill: false,
            incomplete_note,
        })
    }

    /// The profile the recording was made with.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    fn index_at(&self, position_s: f64) -> usize {
        let t = self.t_first + position_s;
        self.samples.t.partition_point(|&s| s <= t + 1e-9)
    }
}

impl Source for ReplaySource {
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn poll(&mut self, now_s: f64, out: &mut Vec<Sample>) {
        let dt = self.last_now_s.map_or(0.0, |l| (now_s - l).max(0.0));
        self.last_now_s = Some(now_s);
        if self.backfill {
            self.backfill = false;
            let from = self.index_at(self.position_s - BACKFILL_S);
            self.next = self.index_at(self.position_s);
            self.samples.copy_to(from..self.next, out);
        }
        if !self.playing {
            return;
        }
        self.position_s = (self.position_s + dt * self.rate).min(self.duration_s);
        let end = self.index_at(self.position_s);
        if end > self.next {
            self.samples.copy_to(self.next..end, out);
            self.next = end;
        }
        if self.next >= self.samples.len() {
            self.playing = false;
        }
    }

    fn control(&mut self, control: &Control) -> Result<(), ControlError> {
        match *control {
            Control::SetPlaying(p) => {
                if p && self.next >= self.samples.len() {
                    // At the end: play again from the start.
                    self.position_s = 0.0;
                    self.next = 0;
                }
                self.playing = p;
            }
            Control::SetRate(r) => {
                if !(REPLAY_RATE_MIN..=REPLAY_RATE_MAX).contains(&r) {
                    return Err(ControlError::OutOfRange {
                        on: SourceKind::Replay,
                        what: "playback rate",
                        value: r,
                        min: REPLAY_RATE_MIN,
                        max: REPLAY_RATE_MAX,
                        unit: "x",
                    });
                }
                self.rate = r;
            }
            Control::Seek(t) => {
                self.position_s = t.clamp(0.0, self.duration_s);
                self.backfill = true;
            }
            _ => return Err(ControlError::not_here(control, SourceKind::Replay)),
        }
        Ok(())
    }

    fn status(&self) -> SourceStatus {
        SourceStatus {
            kind: SourceKind::Replay,
            name: self.name.clone(),
            model: self.model.clone(),
            speed_m_s: 0.0,
            plunge_locked: false,
            pitch_locked: false,
            health: Health::Replay {
                position_s: self.position_s,
                duration_s: self.duration_s,
                rate: self.rate,
                playing: self.playing,
            },
        }
    }

    fn markers(&self) -> Vec<SourceMarker> {
        self.markers.clone()
    }

    fn marks(&self) -> Vec<Mark> {
        self.marks.clone()
    }

    fn start_s(&self) -> f64 {
        self.t_first
    }

    fn take_note(&mut self) -> Option<String> {
        self.incomplete_note.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::Recorder;
    use crate::sim::Channel;

    #[test]
    fn replay_hands_back_every_sample_exact_including_values_of_their_own() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.mcap");
        let profile = Profile::nata2();
        let cal = Calibration::from_profile(&profile);
        let samples: Vec<Sample> = (1..=500)
            .map(|k: i32| {
                let mut s = Sample::from_counts(
                    f64::from(k) / 1000.0,
                    [k, -k, 3 * k, 7, -7, k, 2000, 1, 0],
                    &cal,
                );
                if k == 250 {
                    s.values[Channel::Pitot as usize] += 0.123;
                }
                s
            })
            .collect();
        let mut rec = Recorder::create(&path, &profile, "test").unwrap();
        for s in &samples {
            rec.write_sample(s).unwrap();
        }
        rec.finish().unwrap();
        let mut src = ReplaySource::open(&path).unwrap();
        assert_eq!(src.samples.own_values.len(), 1);
        let mut out = Vec::new();
        src.poll(0.0, &mut out);
        src.poll(1.0, &mut out);
        assert_eq!(out.len(), samples.len());
        for (a, b) in samples.iter().zip(&out) {
            assert_eq!(a.t_s.to_bits(), b.t_s.to_bits());
            assert_eq!(a.counts, b.counts);
            assert_eq!(a.values.map(f64::to_bits), b.values.map(f64::to_bits));
        }
    }
}
