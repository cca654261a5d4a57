//! What the procedures that drive the source share (the gust sweep, the sniffer calibration):
//! their controls go to the acquisition, a refused one ends the procedure with the reason, and
//! their messages go to their own topic of the recording.

use super::Acquisition;
use super::source::Control;
use serde_json::Value;

/// A procedure that asks the source for controls and records messages on its topic.
pub trait Procedure {
    /// Its name in messages, e.g. "the gust sweep's".
    const WHOSE: &'static str;
    /// Its topic in the recording.
    const TOPIC: &'static str;
    fn fail(&mut self, reason: String);
    fn take_messages(&mut self) -> Vec<Value>;
}

/// Applies `controls` in order; the first one the source refuses ends the procedure (its
/// messages recorded) and is the error.
pub fn send<P: Procedure>(
    acq: &mut Acquisition,
    p: &mut P,
    controls: Vec<Control>,
) -> Result<(), String> {
    for c in controls {
        if let Err(e) = acq.apply(c.clone()) {
            let m = format!("{} {} was refused: {e}", P::WHOSE, c.name());
            p.fail(m.clone());
            record(acq, p);
            return Err(m);
        }
    }
    Ok(())
}

/// Records the procedure's messages on its topic.
pub fn record<P: Procedure>(acq: &mut Acquisition, p: &mut P) {
    for m in p.take_messages() {
        acq.record_procedure(P::TOPIC, &m);
    }
}
