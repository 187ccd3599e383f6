//! SafeRig on a recording fake rig: range checks before anything is sent,
//! vent on every exit path, the latch, and what the log says.

use std::sync::{Arc, Mutex};

use rispa_hw::{
    Error, PlantTruth, Result, Rig, RigIdentity, RigReading, SafeRig, SafetyEvent, ValveLimits,
    VentReason,
};

#[derive(Debug, Clone, PartialEq)]
enum Call {
    Command(Vec<f64>),
    Read,
    Vent,
}

/// A rig that records every call and holds the last set-points.
#[derive(Debug, Default)]
struct Fake {
    calls: Arc<Mutex<Vec<Call>>>,
    pressures_pa: Vec<f64>,
    fail_command: bool,
    fail_vent: bool,
}

impl Fake {
    fn new(n: usize) -> (Self, Arc<Mutex<Vec<Call>>>) {
        let calls = Arc::new(Mutex::new(Vec::new()));
        let fake = Self {
            calls: Arc::clone(&calls),
            pressures_pa: vec![f64::NAN; n], // unknown until commanded or vented
            ..Self::default()
        };
        (fake, calls)
    }
}

impl Rig for Fake {
    fn n_channels(&self) -> usize {
        self.pressures_pa.len()
    }
    fn command_all(&mut self, pressures_pa: &[f64]) -> Result<()> {
        self.calls
            .lock()
            .unwrap()
            .push(Call::Command(pressures_pa.to_vec()));
        if self.fail_command {
            return Err(Error::SensorTimeout { channel: 0 });
        }
        self.pressures_pa = pressures_pa.to_vec();
        Ok(())
    }
    fn read_all(&mut self) -> Result<RigReading> {
        self.calls.lock().unwrap().push(Call::Read);
        Ok(RigReading {
            pressure_pa: self.pressures_pa.clone(),
            counts: vec![Some(7); self.pressures_pa.len()],
        })
    }
    fn vent_all(&mut self) -> Result<()> {
        self.calls.lock().unwrap().push(Call::Vent);
        if self.fail_vent {
            return Err(Error::SensorTimeout { channel: 3 });
        }
        self.pressures_pa.iter_mut().for_each(|p| *p = 0.0);
        Ok(())
    }
}

type Events = Arc<Mutex<Vec<SafetyEvent>>>;

fn safe(fake: Fake) -> (SafeRig<Fake>, Events) {
    let events: Events = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&events);
    let rig = SafeRig::new(fake, ValveLimits::paper())
        .with_listener(move |e| sink.lock().unwrap().push(e.clone()));
    (rig, events)
}

#[test]
fn the_paper_range_is_minus_80_to_140_kpa_inclusive() {
    let limits = ValveLimits::paper();
    assert_eq!((limits.min_pa(), limits.max_pa()), (-80e3, 140e3));
    assert!(limits.contains(-80e3) && limits.contains(140e3) && limits.contains(0.0));
    assert!(
        !limits.contains(-80_000.001)
            && !limits.contains(140_000.001)
            && !limits.contains(f64::NAN)
    );
    assert_eq!(ValveLimits::default(), limits);
}

#[test]
fn out_of_range_commands_are_rejected_before_the_rig_sees_them() {
    let (fake, calls) = Fake::new(5);
    let (mut rig, events) = safe(fake);
    for bad in [
        vec![0.0, 0.0, 0.0, 0.0, 150e3],
        vec![-90e3, 0.0, 0.0, 0.0, 0.0],
        vec![0.0, f64::NAN, 0.0, 0.0, 0.0],
        vec![0.0, 0.0, f64::INFINITY, 0.0, 0.0],
    ] {
        assert!(matches!(
            rig.command_all(&bad),
            Err(Error::OutOfRange { .. })
        ));
    }
    let err = rig.command_all(&[0.0; 4]).unwrap_err();
    assert!(
        matches!(
            err,
            Error::DimensionMismatch {
                expected: 5,
                got: 4,
                ..
            }
        ),
        "{err}"
    );
    assert!(
        calls.lock().unwrap().is_empty(),
        "nothing may reach the rig"
    );
    assert!(!rig.is_vented(), "a rejection does not vent");

    let err = rig
        .command_all(&[80e3, 80e3, 80e3, 80e3, 140.5e3])
        .unwrap_err();
    assert!(
        matches!(err, Error::OutOfRange { channel: 4, pressure_pa, min_pa, max_pa }
            if pressure_pa == 140.5e3 && min_pa == -80e3 && max_pa == 140e3)
    );
    let events = events.lock().unwrap();
    assert_eq!(events.len(), 6);
    assert_eq!(
        events[5].to_string(),
        "command rejected: channel 4: pressure 140.5 kPa is outside the valve range -80.000 … 140.000 kPa; nothing was sent"
    );
    assert_eq!(events[5].level(), log::Level::Warn);
}

#[test]
fn in_range_commands_pass_unchanged() {
    let (fake, calls) = Fake::new(5);
    let (mut rig, _) = safe(fake);
    let full_closure = [80e3, 80e3, 80e3, 80e3, 140e3];
    rig.command_all(&full_closure).unwrap();
    rig.command_all(&[-80e3; 5]).unwrap();
    assert_eq!(rig.read_all().unwrap().counts, vec![Some(7); 5]);
    assert_eq!(
        *calls.lock().unwrap(),
        vec![
            Call::Command(full_closure.to_vec()),
            Call::Command(vec![-80e3; 5]),
            Call::Read
        ]
    );
}

#[test]
fn drop_vents_all_channels_and_logs_it() {
    let (fake, calls) = Fake::new(3);
    let (mut rig, events) = safe(fake);
    rig.command_all(&[10e3, 20e3, 30e3]).unwrap();
    drop(rig);
    assert_eq!(
        *calls.lock().unwrap(),
        vec![Call::Command(vec![10e3, 20e3, 30e3]), Call::Vent]
    );
    let events = events.lock().unwrap();
    assert_eq!(
        events[..],
        [SafetyEvent::Vented {
            reason: VentReason::Drop,
            n_channels: 3,
            error: None
        }]
    );
    assert_eq!(
        events[0].to_string(),
        "vent: all 3 channels set to 0 kPa (rig dropped)"
    );
}

#[test]
fn an_untouched_rig_is_vented_on_drop_too() {
    let (fake, calls) = Fake::new(2);
    drop(SafeRig::new(fake, ValveLimits::paper()));
    assert_eq!(*calls.lock().unwrap(), vec![Call::Vent]);
}

#[test]
fn a_panic_vents_while_unwinding() {
    let (fake, calls) = Fake::new(2);
    let events: Events = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&events);
    let outcome = std::panic::catch_unwind(move || {
        let mut rig = SafeRig::new(fake, ValveLimits::paper())
            .with_listener(move |e| sink.lock().unwrap().push(e.clone()));
        rig.command_all(&[50e3, 50e3]).unwrap();
        panic!("controller bug");
    });
    assert!(outcome.is_err());
    assert_eq!(
        *calls.lock().unwrap(),
        vec![Call::Command(vec![50e3, 50e3]), Call::Vent]
    );
    assert!(matches!(
        events.lock().unwrap()[..],
        [SafetyEvent::Vented {
            reason: VentReason::Panic,
            error: None,
            ..
        }]
    ));
}

#[test]
fn vent_sets_0_pa_latches_and_drop_does_not_vent_twice() {
    let (fake, calls) = Fake::new(5);
    let (mut rig, events) = safe(fake);
    rig.command_all(&[80e3; 5]).unwrap();
    rig.vent(VentReason::Signal("SIGINT".into())).unwrap();
    assert_eq!(rig.read_all().unwrap().pressure_pa, vec![0.0; 5]);
    assert!(rig.is_vented());
    let err = rig.command_all(&[1e3; 5]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "the rig was vented (interrupted by SIGINT) and refuses commands until it is re-armed"
    );
    drop(rig);
    assert_eq!(
        *calls.lock().unwrap(),
        vec![Call::Command(vec![80e3; 5]), Call::Vent, Call::Read]
    );
    let events = events.lock().unwrap();
    assert_eq!(
        events[0].to_string(),
        "vent: all 5 channels set to 0 kPa (interrupted by SIGINT)"
    );
    assert_eq!(events[0].level(), log::Level::Warn);
    assert_eq!(events.len(), 2); // the vent and the refused command; no second vent
}

#[test]
fn rearm_accepts_commands_again_and_the_next_drop_vents() {
    let (fake, calls) = Fake::new(1);
    let (mut rig, events) = safe(fake);
    rig.vent(VentReason::Finished).unwrap();
    rig.rearm();
    rig.command_all(&[5e3]).unwrap();
    drop(rig);
    assert_eq!(
        *calls.lock().unwrap(),
        vec![Call::Vent, Call::Command(vec![5e3]), Call::Vent]
    );
    let events = events.lock().unwrap();
    assert_eq!(events[0].level(), log::Level::Info);
    assert_eq!(events[1], SafetyEvent::Rearmed);
    assert!(matches!(
        events[2],
        SafetyEvent::Vented {
            reason: VentReason::Drop,
            ..
        }
    ));
}

#[test]
fn a_hardware_error_vents_and_latches() {
    let (mut fake, calls) = Fake::new(2);
    fake.fail_command = true;
    let (mut rig, events) = safe(fake);
    let err = rig.command_all(&[1e3, 2e3]).unwrap_err();
    assert!(matches!(err, Error::SensorTimeout { channel: 0 }));
    assert!(rig.is_vented());
    assert_eq!(
        *calls.lock().unwrap(),
        vec![Call::Command(vec![1e3, 2e3]), Call::Vent]
    );
    assert!(matches!(
        &events.lock().unwrap()[0],
        SafetyEvent::Vented { reason: VentReason::Error(m), error: None, .. } if m.contains("channel 0")
    ));
}

#[test]
fn a_failed_vent_is_reported_and_retried_on_drop() {
    let (mut fake, calls) = Fake::new(4);
    fake.fail_vent = true;
    let (mut rig, events) = safe(fake);
    assert!(rig.vent(VentReason::Finished).is_err());
    drop(rig);
    assert_eq!(*calls.lock().unwrap(), vec![Call::Vent, Call::Vent]);
    let events = events.lock().unwrap();
    assert_eq!(events.len(), 2);
    assert_eq!(events[0].level(), log::Level::Error);
    assert!(
        events[0]
            .to_string()
            .starts_with("vent FAILED for the 4 channels (normal end)"),
        "{}",
        events[0]
    );
}

#[test]
fn a_rig_chosen_at_run_time_can_be_wrapped_and_sent_to_another_thread() {
    fn assert_send<T: Send>(_: &T) {}
    let (fake, calls) = Fake::new(2);
    let boxed: Box<dyn Rig + Send> = Box::new(fake);
    let mut rig = SafeRig::new(boxed, ValveLimits::paper());
    assert_send(&rig);
    std::thread::spawn(move || rig.command_all(&[0.0, 1e3]).unwrap())
        .join()
        .unwrap();
    assert_eq!(
        *calls.lock().unwrap(),
        vec![Call::Command(vec![0.0, 1e3]), Call::Vent]
    );
}

#[test]
fn limits_must_allow_venting() {
    assert!(ValveLimits::new(-10e3, 10e3).is_ok());
    for (min, max) in [
        (1e3, 10e3),
        (-10e3, -1e3),
        (f64::NAN, 1e3),
        (-1e3, f64::INFINITY),
    ] {
        assert!(ValveLimits::new(min, max).is_err());
    }
}

/// A rig that answers every optional question with something recognisable.
#[derive(Debug, Default)]
struct Talkative {
    notes: Vec<String>,
}

impl Rig for Talkative {
    fn n_channels(&self) -> usize {
        3
    }
    fn command_all(&mut self, _: &[f64]) -> Result<()> {
        Ok(())
    }
    fn read_all(&mut self) -> Result<RigReading> {
        Ok(RigReading {
            pressure_pa: vec![1e3, 2e3, 3e3],
            counts: vec![Some(11), None, Some(13)],
        })
    }
    fn vent_all(&mut self) -> Result<()> {
        Ok(())
    }
    fn identity(&self) -> RigIdentity {
        RigIdentity {
            kind: "talkative".into(),
            name: "bench".into(),
            n_channels: 3,
            instance: "unit 7".into(),
        }
    }
    fn simulated(&self) -> bool {
        true
    }
    fn truth(&self) -> Option<PlantTruth> {
        Some(PlantTruth {
            time_secs: 2.5,
            spas: Vec::new(),
        })
    }
    fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }
    fn reference_occlusion(&mut self) -> Option<Vec<f64>> {
        Some(vec![0.25, 0.5, 0.75])
    }
}

#[test]
fn everything_but_commands_passes_through_unchanged() {
    let talkative = Talkative {
        notes: vec!["retry absorbed".into()],
    };
    let mut rig = SafeRig::new(talkative, ValveLimits::paper());
    assert_eq!(rig.n_channels(), 3);
    assert_eq!(rig.identity(), rig.inner().identity());
    assert_eq!(rig.identity().instance, "unit 7");
    assert!(rig.simulated());
    assert_eq!(rig.truth().map(|t| t.time_secs), Some(2.5));
    assert_eq!(rig.reference_occlusion(), Some(vec![0.25, 0.5, 0.75]));
    assert_eq!(rig.take_notes(), vec!["retry absorbed".to_string()]);
    assert!(rig.take_notes().is_empty());
    let reading = rig.read_all().unwrap();
    assert_eq!(reading.pressure_pa, vec![1e3, 2e3, 3e3]);
    assert_eq!(reading.counts, vec![Some(11), None, Some(13)]);
    assert!(!rig.is_vented());
    // And the fake's defaults (not simulated, no truth) pass through too.
    let (fake, _) = Fake::new(2);
    let (mut plain, _) = safe(fake);
    assert!(!plain.simulated());
    assert_eq!(plain.truth(), None);
    assert_eq!(plain.reference_occlusion(), None);
}

#[test]
fn the_limits_given_are_the_limits_enforced_and_reported() {
    let limits = ValveLimits::new(-20e3, 30e3).unwrap();
    assert_eq!((limits.min_pa(), limits.max_pa()), (-20e3, 30e3));
    let (fake, calls) = Fake::new(2);
    let mut rig = SafeRig::new(fake, limits);
    assert_eq!(rig.limits(), limits);
    rig.command_all(&[-20e3, 30e3]).unwrap();
    let err = rig.command_all(&[0.0, 30.5e3]).unwrap_err();
    assert!(
        matches!(&err, Error::OutOfRange { channel: 1, min_pa, max_pa, .. } if *min_pa == -20e3 && *max_pa == 30e3),
        "{err}"
    );
    assert_eq!(
        *calls.lock().unwrap(),
        vec![Call::Command(vec![-20e3, 30e3])]
    );
}

#[test]
fn each_event_is_logged_at_its_level() {
    let vented = |reason: VentReason, error: Option<&str>| SafetyEvent::Vented {
        reason,
        n_channels: 5,
        error: error.map(str::to_string),
    };
    let cases = [
        (vented(VentReason::Finished, None), log::Level::Info),
        (
            vented(VentReason::Requested("between repeats".into()), None),
            log::Level::Info,
        ),
        (SafetyEvent::Rearmed, log::Level::Info),
        (
            vented(VentReason::Signal("SIGINT".into()), None),
            log::Level::Warn,
        ),
        (vented(VentReason::Panic, None), log::Level::Warn),
        (vented(VentReason::Drop, None), log::Level::Warn),
        (
            vented(VentReason::Error("bus".into()), None),
            log::Level::Warn,
        ),
        (
            SafetyEvent::Rejected {
                message: "out of range".into(),
            },
            log::Level::Warn,
        ),
        (
            vented(VentReason::Finished, Some("NACK")),
            log::Level::Error,
        ),
    ];
    for (event, level) in cases {
        assert_eq!(event.level(), level, "{event}");
    }
}

#[test]
fn every_vent_reason_says_what_happened() {
    let text = |reason: VentReason| {
        SafetyEvent::Vented {
            reason,
            n_channels: 5,
            error: None,
        }
        .to_string()
    };
    assert_eq!(
        text(VentReason::Finished),
        "vent: all 5 channels set to 0 kPa (normal end)"
    );
    assert!(text(VentReason::Signal("SIGTERM".into())).ends_with("(interrupted by SIGTERM)"));
    assert!(text(VentReason::Error("bus stuck".into())).ends_with("(error: bus stuck)"));
    assert!(text(VentReason::Panic).ends_with("(panic)"));
    assert!(text(VentReason::Drop).ends_with("(rig dropped)"));
    assert!(text(VentReason::Requested("calibration".into())).ends_with("(requested: calibration)"));
    assert_eq!(
        SafetyEvent::Rejected {
            message: "too high".into()
        }
        .to_string(),
        "command rejected: too high"
    );
    assert_eq!(
        SafetyEvent::Rearmed.to_string(),
        "re-armed: commands accepted again"
    );
}

#[test]
fn a_replaced_or_removed_listener_hears_nothing_more() {
    let (fake, _) = Fake::new(2);
    let (mut rig, events) = safe(fake);
    rig.vent(VentReason::Finished).unwrap();
    let later: Events = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&later);
    rig.set_listener(Some(Box::new(move |e: &SafetyEvent| {
        sink.lock().unwrap().push(e.clone())
    })));
    rig.rearm();
    assert_eq!(events.lock().unwrap().len(), 1);
    assert_eq!(*later.lock().unwrap(), vec![SafetyEvent::Rearmed]);
    rig.set_listener(None);
    rig.vent(VentReason::Finished).unwrap();
    assert_eq!(later.lock().unwrap().len(), 1);
}

#[test]
fn debug_shows_the_rig_the_limits_and_the_latch() {
    let (fake, _) = Fake::new(2);
    let (mut rig, _) = safe(fake);
    rig.vent(VentReason::Finished).unwrap();
    let text = format!("{rig:?}");
    assert!(text.starts_with("SafeRig"), "{text}");
    assert!(text.contains("Fake") && text.contains("min_pa"), "{text}");
    assert!(text.contains("Finished"), "{text}");
}

#[test]
fn vent_all_through_the_rig_trait_vents_latches_and_reports_failure() {
    let (fake, calls) = Fake::new(3);
    let (mut rig, events) = safe(fake);
    rig.command_all(&[10e3, 20e3, 30e3]).unwrap();
    Rig::vent_all(&mut rig).unwrap();
    assert_eq!(rig.inner().pressures_pa, vec![0.0; 3]);
    assert!(rig.is_vented());
    assert!(matches!(
        &events.lock().unwrap()[0],
        SafetyEvent::Vented { reason: VentReason::Requested(note), error: None, .. } if note == "vent_all"
    ));
    assert_eq!(calls.lock().unwrap().last(), Some(&Call::Vent));
    let (mut fake, _) = Fake::new(3);
    fake.fail_vent = true;
    let (mut rig, _) = safe(fake);
    assert!(Rig::vent_all(&mut rig).is_err());
}
