//! The real drivers on the register-level simulated bus: both topologies,
//! start-up checks, bus faults, fresh samples, recoveries (a sensor reset,
//! an ADC in continuous mode), a replay against the mock, and a replay in
//! real time whose slow ADCs make it late.

use rispa_analysis::analysis::{analyze, AnalysisOptions};
use rispa_hw::config::RigConfig;
use rispa_hw::pacing::OverrunPolicy;
use rispa_hw::pacing::{Pacing, StopRequest, SIGINT};
use rispa_hw::sim_bus::{SimFault, SimOptions, SimRig};
use rispa_hw::{
    Error, MockConfig, Part, Rig, RigKind, RigSpec, SafeRig, StartOptions, ValveLimits,
};
use rispa_lab::replay::{
    replay, ControlMode, ReplayOptions, ReplayPlan, ReplayProgress, ReplayStatus,
};

use crate::lab::replay::{fast, mock, trajectory, SEED};

fn dual() -> RigConfig {
    RigConfig::from_toml_str(RigConfig::DUAL_EXAMPLE_TOML).unwrap()
}

fn bipolar() -> RigConfig {
    RigConfig::from_toml_str(RigConfig::EXAMPLE_TOML).unwrap()
}

fn faults(specs: &[&str]) -> SimOptions {
    SimOptions {
        faults: specs
            .iter()
            .map(|s| s.parse::<SimFault>().unwrap())
            .collect(),
        ..SimOptions::default()
    }
}

fn open(config: &RigConfig, sim: &SimOptions) -> rispa_hw::Result<SimRig> {
    SimRig::open(
        config,
        MockConfig::paper(5, SEED),
        sim,
        &StartOptions::default(),
    )
    .map(|(r, _)| r)
}

/// Holds `pressure_pa` on every channel for `secs` at 20 Hz; returns the last reading.
fn hold(rig: &mut SimRig, pressure_pa: f64, secs: f64) -> rispa_hw::RigReading {
    let mut last = rig.read_all().unwrap();
    for _ in 0..(secs * 20.0) as usize {
        rig.command_all(&[pressure_pa; 5]).unwrap();
        last = rig.read_all().unwrap();
    }
    last
}

#[test]
fn both_topologies_follow_vacuum_and_pressure_through_the_drivers() {
    for config in [dual(), bipolar()] {
        let (mut rig, report) = SimRig::open(
            &config,
            MockConfig::paper(5, SEED),
            &SimOptions::default(),
            &StartOptions::default(),
        )
        .unwrap();
        assert!(report.eeprom.iter().all(|e| e.ok), "{:?}", report.eeprom);
        let n_inputs = if config.name == "dual-ring" { 15 } else { 5 };
        assert_eq!(report.self_test.len(), n_inputs);
        for (target, tol) in [(80e3, 1.5e3), (-60e3, 1.5e3), (140e3, 1.5e3)] {
            let reading = hold(&mut rig, target, 2.0);
            let truth = rig.truth().unwrap();
            for i in 0..5 {
                assert!(
                    (truth.spas[i].pressure_pa - target).abs() < tol,
                    "{} SPA {i}: {}",
                    config.name,
                    truth.spas[i].pressure_pa
                );
                assert!(
                    (reading.pressure_pa[i] - target).abs() < 3e3,
                    "{} feedback {i}: {}",
                    config.name,
                    reading.pressure_pa[i]
                );
                assert!(reading.counts[i].is_some());
            }
        }
        rig.vent_all().unwrap();
        let reading = hold(&mut rig, 0.0, 1.0);
        assert!(
            reading.pressure_pa.iter().all(|p| p.abs() < 2e3),
            "{:?}",
            reading.pressure_pa
        );
        // 20 Hz in simulated time: the bus traffic fits the period.
        let t0 = rig.truth().unwrap().time_secs;
        hold(&mut rig, 10e3, 1.0);
        let dt = rig.truth().unwrap().time_secs - t0;
        assert!(
            (dt - 1.0).abs() < 0.05,
            "{}: {dt} s for 20 ticks",
            config.name
        );
    }
}

#[test]
fn an_unprepared_eeprom_refuses_the_start_unless_overridden() {
    let sim = faults(&["unprepared:0x70.2/0x61"]);
    let err = open(&dual(), &sim).unwrap_err();
    assert!(
        matches!(&err, Error::Channel { channel: 2, part: Part::PressureDac, cause } if matches!(**cause, Error::EepromNotVent { found_code: 2048, vent_code: 0, .. })),
        "{err}"
    );
    assert!(
        err.to_string().contains("would power up at 250.1 kPa"),
        "{err}"
    );
    let start = StartOptions {
        allow_unprepared_eeprom: true,
        ..StartOptions::default()
    };
    let (_, report) = SimRig::open(&dual(), MockConfig::paper(5, SEED), &sim, &start).unwrap();
    assert_eq!(report.eeprom.iter().filter(|e| !e.ok).count(), 1);
    assert_eq!(report.warnings.len(), 1);
}

#[test]
fn a_nack_burst_is_absorbed_and_logged_a_persistent_nack_faults() {
    // Channel 1's pressure DAC NACKs two transactions at 2 s: within the 3 tries.
    let mut rig = open(&dual(), &faults(&["nack:0x70.1/0x61@2.0*2"])).unwrap();
    hold(&mut rig, 50e3, 3.0);
    let notes = rig.take_notes();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("0x61") && n.contains("2 failed tries") && n.contains("absorbed")),
        "{notes:?}"
    );
    let (_, nacks) = rispa_hw::sim_bus::SimWorld::counters(&rig.world().lock().unwrap());
    assert_eq!(nacks, 2);

    let mut rig = open(&dual(), &faults(&["nack:0x70.1/0x61@2.0"])).unwrap();
    rig.read_all().unwrap();
    let mut failed = None;
    for _ in 0..60 {
        if let Err(e) = rig.command_all(&[50e3; 5]) {
            failed = Some(e);
            break;
        }
        rig.read_all().unwrap();
    }
    let err = failed.expect("a persistent NACK must fail the command");
    assert!(err.is_rig_fault(), "{err}");
    assert!(
        matches!(
            &err,
            Error::Channel {
                channel: 1,
                part: Part::PressureDac,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn vent_all_tries_every_channel_when_one_fails() {
    let config = bipolar();
    let mut rig = open(&config, &faults(&["nack:0x70.1/0x62@3.0"])).unwrap();
    hold(&mut rig, 100e3, 0.5);
    // From 3 s on, channel 1's DAC NACKs everything.
    rig.world().lock().unwrap().wait_until_secs(5.0);
    let err = rig.vent_all().unwrap_err();
    assert!(
        matches!(
            &err,
            Error::Channel {
                channel: 1,
                part: Part::ValveDac,
                ..
            }
        ),
        "{err}"
    );
    let codes = rig.world().lock().unwrap().dac_codes();
    let vented = codes.iter().filter(|(_, code, _)| *code == 1638).count();
    assert_eq!(vented, 4, "every other channel vented: {codes:?}");
    assert!(codes
        .iter()
        .any(|(name, code, _)| name.contains("channel 1") && *code != 1638));
}

#[test]
fn vent_all_on_the_dual_rig_vents_everything_but_the_failed_dac_and_names_it() {
    // Channel 0, the first one vented, loses its pressure DAC at 3 s: the
    // vent must go on to its own vacuum DAC and to every other channel.
    let mut rig = open(&dual(), &faults(&["nack:0x70.0/0x61@3.0"])).unwrap();
    hold(&mut rig, 100e3, 0.5);
    rig.world().lock().unwrap().wait_until_secs(5.0);
    let err = rig.vent_all().unwrap_err();
    assert!(
        matches!(
            &err,
            Error::Channel {
                channel: 0,
                part: Part::PressureDac,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("channel 0"), "{err}");
    // Every DAC of the dual example vents at code 0.
    let codes = rig.world().lock().unwrap().dac_codes();
    assert_eq!(codes.len(), 10, "{codes:?}");
    let held: Vec<&(String, u16, u16)> = codes.iter().filter(|(_, code, _)| *code != 0).collect();
    assert_eq!(
        held.len(),
        1,
        "only the failed DAC holds pressure: {codes:?}"
    );
    assert!(
        held[0].0.starts_with("channel 0 ") && held[0].0.contains("0x61"),
        "{codes:?}"
    );
    // The next vent tries the failed DAC again and still reports it.
    assert!(rig.vent_all().is_err());
}

#[test]
fn a_stuck_ready_bit_gives_invalid_samples_not_old_ones() {
    let mut rig = open(&dual(), &faults(&["stuck-ready:0x70.3/0x13@3.0"])).unwrap();
    let before = hold(&mut rig, 20e3, 0.5);
    assert!(before.counts[3].is_some());
    let after = hold(&mut rig, 20e3, 2.0);
    assert_eq!(after.counts[3], None);
    assert!(after
        .counts
        .iter()
        .enumerate()
        .all(|(i, c)| i == 3 || c.is_some()));
    assert!(rig
        .take_notes()
        .iter()
        .any(|n| n.contains("channel 3") && n.contains("not fresh")));
}

#[test]
fn slow_adcs_at_their_worst_oscillator_do_not_time_out() {
    // 8 samples/s, 10 % slow: 138 ms per conversion, inside the budget.
    let text = RigConfig::EXAMPLE_TOML.replace("data_rate_sps = 860", "data_rate_sps = 8");
    let config = RigConfig::from_toml_str(&text).unwrap();
    let sim = SimOptions {
        adc_oscillator_error: 0.1,
        ..SimOptions::default()
    };
    let mut rig = open(&config, &sim).unwrap();
    let reading = rig.read_all().unwrap();
    assert_eq!(reading.pressure_pa.len(), 5);
}

#[test]
fn a_stuck_mux_is_reset_through_its_line_or_faults_without_one() {
    // The start-up (with its 1 s self-test) ends before 3 s.
    let mut rig = open(&dual(), &faults(&["mux-stuck:0x70@3.0=6"])).unwrap();
    hold(&mut rig, 30e3, 3.0); // recovers by the reset on GPA7
    let mut rig = open(&bipolar(), &faults(&["mux-stuck:0x70@3.0=6"])).unwrap();
    rig.read_all().unwrap();
    let mut err = None;
    for _ in 0..80 {
        if let Err(e) = rig.read_all() {
            err = Some(e);
            break;
        }
    }
    let err = err.expect("a stuck mux without a reset line must fault");
    assert!(
        matches!(
            err.root(),
            Error::MuxStuck {
                address: 0x70,
                reset_tried: false,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn a_wrong_product_id_or_a_missing_device_fails_the_start_naming_it() {
    let err = open(&dual(), &faults(&["wrong-id:0x70.4/0x13"])).unwrap_err();
    assert!(
        matches!(&err, Error::Channel { channel: 4, part: Part::RangeSensor, cause } if matches!(**cause, Error::WrongDevice { found: 0x11, .. })),
        "{err}"
    );
    let err = open(&dual(), &faults(&["missing:0x4a"])).unwrap_err();
    assert!(err.to_string().contains("0x4a"), "{err}");
}

#[test]
fn replay_of_the_60_percent_step_matches_the_mock_within_1_percent() {
    let dir = tempfile::tempdir().unwrap();
    let traj = trajectory(dir.path(), 0.6, None);
    let plan = ReplayPlan::load(&traj).unwrap();
    let options = fast(1, ControlMode::OpenLoop);
    let stop = rispa_hw::pacing::StopRequest::new();

    let mut on_mock = mock(SEED);
    let out_mock = dir.path().join("mock.mcap");
    replay(&mut on_mock, &plan, None, &out_mock, &options, &stop, None).unwrap();

    let (sim, _) = SimRig::open(
        &dual(),
        MockConfig::paper(5, SEED),
        &SimOptions::default(),
        &StartOptions::default(),
    )
    .unwrap();
    let mut on_sim = SafeRig::new(sim, ValveLimits::paper());
    let out_sim = dir.path().join("sim.mcap");
    let report = replay(&mut on_sim, &plan, None, &out_sim, &options, &stop, None).unwrap();
    assert_eq!(report.status, ReplayStatus::Completed);

    let a_mock = analyze(
        &rispa_mcap::read(&out_mock).unwrap(),
        &AnalysisOptions::default(),
    )
    .unwrap();
    let a_sim = analyze(
        &rispa_mcap::read(&out_sim).unwrap(),
        &AnalysisOptions::default(),
    )
    .unwrap();
    for (m, s) in a_mock.rows.iter().zip(&a_sim.rows) {
        let (tm, ts) = (m.truth.as_ref().unwrap(), s.truth.as_ref().unwrap());
        assert!(
            (tm.error - ts.error).abs() <= 0.01,
            "SPA {}: truth error {} (mock) vs {} (sim)",
            m.spa,
            tm.error,
            ts.error
        );
        assert!(
            (m.measured.error - s.measured.error).abs() <= 0.01,
            "SPA {}: {} vs {}",
            m.spa,
            m.measured.error,
            s.measured.error
        );
    }
}

/// The bipolar example with every ADC at 8 samples/s.
fn slow_adcs() -> RigConfig {
    let text = RigConfig::EXAMPLE_TOML.replace("data_rate_sps = 860", "data_rate_sps = 8");
    RigConfig::from_toml_str(&text).unwrap()
}

#[test]
fn a_sensor_reset_mid_run_is_found_and_its_counts_stay_valid_and_right() {
    // At 3 s channel 2's VCNL4010 is back at its power-up registers: 20 mA
    // instead of 200 mA, a tenth of the counts, still flagged ready.
    let mut rig = open(&bipolar(), &faults(&["sensor-reset:0x70.2/0x13@3.0"])).unwrap();
    let before = hold(&mut rig, 20e3, 0.5).counts[2].unwrap();
    assert!(rig.take_notes().is_empty());
    let after = hold(&mut rig, 20e3, 3.0).counts[2].unwrap();
    assert!(
        f64::from(after) > 0.7 * f64::from(before),
        "{before} counts before the reset, {after} after"
    );
    let notes = rig.take_notes();
    let note = notes
        .iter()
        .find(|n| n.starts_with("channel 2: ") && n.contains("the sensor was reset"))
        .unwrap_or_else(|| panic!("{notes:?}"));
    // The sample the reset spoiled was the tenth the fault makes it, and was discarded.
    let discarded: u32 = note
        .split("its ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{note}"));
    assert!(
        f64::from(discarded) < 0.2 * f64::from(before),
        "{discarded} vs {before}: {note}"
    );
    assert_eq!(notes.len(), 1, "one reset, one note: {notes:?}");
}

#[test]
fn an_adc_left_in_continuous_mode_is_recovered_at_the_start_and_mid_run() {
    let (mut rig, report) = SimRig::open(
        &bipolar(),
        MockConfig::paper(5, SEED),
        &faults(&["continuous:0x70.5/0x48"]),
        &StartOptions::default(),
    )
    .unwrap();
    assert!(
        report
            .warnings
            .iter()
            .any(|w| w.contains("ADS1115 at 0x48") && w.contains("continuous mode")),
        "{:?}",
        report.warnings
    );
    let reading = hold(&mut rig, 30e3, 1.0);
    assert!(
        reading.pressure_pa.iter().all(|p| (p - 30e3).abs() < 3e3),
        "{:?}",
        reading.pressure_pa
    );
    // Switched by another program at 3 s: set back before the next trigger.
    let mut rig = open(&bipolar(), &faults(&["continuous:0x70.5/0x49@3.0"])).unwrap();
    hold(&mut rig, 30e3, 3.0);
    let notes = rig.take_notes();
    assert!(
        notes
            .iter()
            .any(|n| n.starts_with("channel 4 feedback ADC: ADS1115 at 0x49")
                && n.contains("continuous")),
        "{notes:?}"
    );
}

/// A replay paced in real time on the 8 SPS rig, stopped after `ticks`
/// ticks (or at its end), with `overrun` as its policy.
fn slow_replay(
    dir: &std::path::Path,
    overrun: rispa_hw::pacing::OverrunPolicy,
    ticks: u64,
) -> (rispa_lab::replay::ReplayReport, rispa_mcap::Recording) {
    let config_path = dir.join("rig8.toml");
    std::fs::write(&config_path, slow_adcs().to_toml_string().unwrap()).unwrap();
    let plan = ReplayPlan::load(trajectory(dir, 0.6, None)).unwrap();
    let mut spec = RigSpec::mock(MockConfig::paper(5, SEED));
    spec.kind = RigKind::I2cSim;
    spec.config_path = Some(config_path);
    spec.pacing = Pacing::RealTime;
    let mut rig = spec.open(1.0 / plan.rate_hz).unwrap();
    let options = ReplayOptions {
        pacing: Pacing::RealTime,
        overrun,
        ..fast(1, ControlMode::OpenLoop)
    };
    let stop = StopRequest::new();
    let stopper = stop.clone();
    let mut seen = 0;
    let mut progress = |_: ReplayProgress| {
        seen += 1;
        if seen >= ticks {
            stopper.request(SIGINT);
        }
    };
    let out = dir.join("slow.mcap");
    let report = replay(
        &mut rig,
        &plan,
        None,
        &out,
        &options,
        &stop,
        Some(&mut progress),
    )
    .unwrap();
    (report, rispa_mcap::read(&out).unwrap())
}

#[test]
fn a_real_time_replay_on_8_sps_adcs_overruns_and_skips_what_it_missed() {
    // Paced in real time (--speed 1), the simulated bus takes real time: a
    // tick reads five inputs at 8 samples/s, each conversion alone 125 ms,
    // against a 50 ms period, so every tick after the first starts more
    // than half a period late.
    let dir = tempfile::tempdir().unwrap();
    let (report, recording) = slow_replay(dir.path(), OverrunPolicy::Skip, 4);
    assert_eq!(report.status, ReplayStatus::Interrupted { signal: SIGINT });
    let jitter = report.jitter;
    assert!(jitter.ticks >= 4, "{jitter:?}");
    assert!(jitter.overruns >= jitter.ticks - 1, "{jitter:?}");
    // Each late tick is in the log with the deadlines it skipped: at least
    // 11 of them (more than 625 ms late at 50 ms a period).
    let late: Vec<&str> = recording
        .log
        .iter()
        .filter(|l| l.name == "rispa.timing" && l.message.starts_with("late tick"))
        .map(|l| l.message.as_str())
        .collect();
    assert!(late.len() as u64 >= jitter.overruns.min(3), "{late:?}");
    for line in &late {
        let skipped: u64 = line
            .split("; ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no skipped count in {line}"));
        assert!(skipped >= 11, "{line}");
    }
    // The ticks after a late one target the next deadline still ahead: the
    // clock's tick count runs ahead of the ticks done by what was skipped.
    assert!(late.len() >= 2, "{late:?}");
}

#[test]
fn under_the_stop_policy_the_first_late_tick_ends_the_replay_as_a_fault() {
    let dir = tempfile::tempdir().unwrap();
    let (report, recording) = slow_replay(dir.path(), OverrunPolicy::Stop, 50);
    let ReplayStatus::Faulted(fault) = &report.status else {
        panic!("{:?}", report.status);
    };
    assert!(
        fault.message.contains("late tick") && fault.message.contains("stop"),
        "{}",
        fault.message
    );
    assert!(report.vent.vented, "{:?}", report.vent);
    assert!(recording.log.iter().any(|l| l.name == "rispa.vent"));
}

/// Sets its flag when dropped: stands for the watchdog's magic close.
struct Closes(std::sync::Arc<std::sync::atomic::AtomicBool>);

impl Drop for Closes {
    fn drop(&mut self) {
        self.0.store(true, std::sync::atomic::Ordering::SeqCst);
    }
}

#[test]
fn the_watchdog_stays_armed_when_the_last_vent_failed() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    for (faults, vent_fails) in [(&[][..], false), (&["nack:0x70.2/0x62@2.0"][..], true)] {
        let mut rig = open(&bipolar(), &self::faults(faults)).unwrap();
        let closed = Arc::new(AtomicBool::new(false));
        let dog = Closes(Arc::clone(&closed));
        rig.set_tick(Box::new(move || {
            let _kick = &dog;
            Ok(())
        }));
        hold(&mut rig, 20e3, 1.0);
        // Past the fault's time (2 s), reading only: the DAC is not written.
        for _ in 0..30 {
            rig.read_all().unwrap();
        }
        assert_eq!(rig.vent_all().is_err(), vent_fails, "{faults:?}");
        drop(rig);
        // A clean vent closes the watchdog; a failed one leaves it to reset the board.
        assert_eq!(closed.load(Ordering::SeqCst), !vent_fails, "{faults:?}");
    }
}

#[test]
fn a_dac_behind_a_mux_without_a_reset_line_is_warned_about_at_the_start() {
    // The bipolar example's DACs sit behind 0x70, which has no reset line;
    // the dual example's mux has one.
    let bipolar_warnings = bipolar().unventable_behind_a_stuck_mux();
    assert_eq!(bipolar_warnings.len(), 5, "{bipolar_warnings:?}");
    assert!(
        bipolar_warnings[2].starts_with("channel 2 dac sits behind mux 0x70 port"),
        "{}",
        bipolar_warnings[2]
    );
    assert!(dual().unventable_behind_a_stuck_mux().is_empty());
    let (_, report) = SimRig::open(
        &bipolar(),
        MockConfig::paper(5, SEED),
        &SimOptions::default(),
        &StartOptions::default(),
    )
    .unwrap();
    assert!(
        report
            .warnings
            .iter()
            .filter(|w| w.contains("no reset line"))
            .count()
            == 5,
        "{:?}",
        report.warnings
    );
}
