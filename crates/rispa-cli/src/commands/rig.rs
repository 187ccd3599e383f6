//! What the rig commands share: the rig flags as a `RigSpec`, signals, the progress bar.

use std::io::IsTerminal;
use std::net::SocketAddr;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use rispa_core::defaults;
use rispa_hw::pacing::{StopRequest, STOP_SIGNALS};
use rispa_hw::realtime::RealtimeOptions;
use rispa_hw::{MockConfig, RigKind, RigSpec, StartOptions};
use rispa_mcap::Invocation;
use rispa_ops::{Context, Progress, Step};

use crate::cli::RigArgs;

/// The rig the flags name.
///
/// # Errors
/// A [`super::UsageError`] (exit 2) for a malformed `--fault` or flags that
/// do not go together (`--rig i2c` without `--rig-config`, a fault on a real
/// rig, a fault channel the mock does not have).
pub fn spec(args: &RigArgs) -> Result<RigSpec> {
    let (plant, bus_faults) = rispa_ops::rig::parse_faults(&args.faults).map_err(super::usage)?;
    let mut mock = MockConfig::paper(args.spas.unwrap_or(defaults::SPAS), args.seed);
    mock.faults = plant;
    let spec = RigSpec {
        kind: args.rig,
        mock,
        config_path: args.rig_config.clone(),
        pacing: args.speed,
        start: StartOptions {
            allow_unprepared_eeprom: args.allow_unprepared_dac,
            ..StartOptions::default()
        },
        bus_faults,
        realtime: realtime(args),
        overrun: args.overrun,
    };
    // The checks of the flags alone (no file is read: the twin is left out).
    let flags_only = RigSpec {
        config_path: spec
            .config_path
            .clone()
            .filter(|_| spec.kind != RigKind::Mock),
        ..spec.clone()
    };
    flags_only.validate().map_err(super::usage)?;
    Ok(spec)
}

/// The real-time scheduling the flags ask for: none, or `--realtime`'s
/// standard settings with the priority and CPU the flags give.
fn realtime(args: &RigArgs) -> RealtimeOptions {
    if !(args.realtime || args.realtime_priority.is_some() || args.realtime_cpu.is_some()) {
        return RealtimeOptions::default();
    }
    let standard = RealtimeOptions::standard();
    RealtimeOptions {
        fifo_priority: args.realtime_priority.or(standard.fifo_priority),
        cpu: args.realtime_cpu,
        ..standard
    }
}

/// A stop request that SIGINT (Ctrl-C), SIGTERM, SIGHUP (the terminal or
/// SSH session went away) and SIGQUIT set; the loops check it every tick.
pub fn stop_on_signals() -> Result<StopRequest> {
    let stop = StopRequest::new();
    for signal in STOP_SIGNALS {
        // The signal number is stored, so the loop can say which one came.
        signal_hook::flag::register_usize(signal, stop.as_arc(), signal as usize)
            .map_err(|e| anyhow::anyhow!("cannot install the handler for signal {signal}: {e}"))?;
    }
    Ok(stop)
}

/// Runs `step` as the CLI runs every long step: the stop signals end it,
/// and a progress bar labelled `what` follows it (`note` may add to the bar
/// at each update, as replay's repeat counter does).
pub fn run_with_progress<S: Step>(
    step: &S,
    what: &str,
    note: impl FnMut(&ProgressBar, &Progress) + Send,
) -> Result<S::Report> {
    run_live(step, what, None, note)
}

/// [`run_with_progress`] for a rig run, also served live at `live`
/// (`--live`), with a line saying where to connect.
pub fn run_live<S: Step>(
    step: &S,
    what: &str,
    live: Option<SocketAddr>,
    mut note: impl FnMut(&ProgressBar, &Progress) + Send,
) -> Result<S::Report> {
    let bar = progress_bar(0, what);
    let mut progress = |p: Progress| {
        bar.set_length(p.total);
        bar.set_position(p.done);
        note(&bar, &p);
    };
    let mut context = Context::new(Invocation::cli())
        .with_stop(stop_on_signals()?)
        .with_progress(&mut progress);
    if let Some(addr) = live {
        eprintln!(
            "live view: ws://{addr} (Foxglove: Open connection → Foxglove WebSocket; the same topics as the recording)"
        );
        context = context.with_live(addr);
    }
    let report = step.run(&mut context);
    bar.finish_and_clear();
    Ok(report?)
}

/// A progress bar on stderr when it is a terminal, hidden otherwise.
pub fn progress_bar(total: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    let style = ProgressStyle::with_template(
        "{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} ticks ({eta} left)",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style.progress_chars("=> "));
    bar.set_message(what.to_string());
    bar
}
