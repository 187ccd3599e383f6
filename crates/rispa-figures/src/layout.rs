//! A Foxglove layout for rispa files: the ring in the 3D panel, occlusion and pressure per SPA in plots, the log.
//!
//! Import it in Foxglove (Layouts → Import from file) and open any rispa file:
//! the 3D panel shows `/rispa/scene` seen from above in the `rispa` frame;
//! the occlusion plot shows per SPA the reference, the simulated state
//! (trajectories), the measured occlusion and the mock's truth (recordings);
//! the pressure plot the command and the valve feedback; the log panel
//! `/rispa/log`. Series a file does not have stay empty.

use std::path::PathBuf;

use serde_json::{json, Value};

use crate::chart::{palette, Rgb};
use crate::error::{Error, Result};
use crate::{check_output, kinds::has_extension, write_output};

/// Most SPAs a layout plots (Foxglove's plot legends become unreadable beyond).
pub const MAX_LAYOUT_SPAS: usize = 12;

/// One plot series of SPA `i`: `topic.field[i]`, labelled `SPA i what`.
fn path(i: usize, &(topic, field, what, enabled): &PlotSeries) -> Value {
    json!({
        "value": format!("{topic}.{field}[{i}]"),
        "enabled": enabled,
        "timestampMethod": "receiveTime",
        "label": format!("SPA {i} {what}"),
        "color": color(i),
    })
}

/// A plot's series of each SPA: topic, field, what the label says, shown at first.
type PlotSeries = (&'static str, &'static str, &'static str, bool);

/// The occlusion plot's series of each SPA.
const OCCLUSION_SERIES: [PlotSeries; 4] = [
    ("/rispa/reference", "occlusion", "reference", true),
    ("/rispa/state", "occlusion", "simulated", true),
    ("/rispa/sensors", "occlusion", "measured", true),
    ("/rispa/truth", "occlusion", "truth (mock)", false),
];

/// The pressure plot's series of each SPA.
const PRESSURE_SERIES: [PlotSeries; 2] = [
    ("/rispa/command", "pressure_kpa", "command (kPa)", true),
    (
        "/rispa/sensors",
        "pressure_kpa",
        "valve feedback (kPa)",
        false,
    ),
];

/// SPA `i`'s colour as `#rrggbb`: the figures' palette (Okabe and Ito).
fn color(i: usize) -> String {
    let Rgb(r, g, b) = palette(i);
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// A plot panel of `series` for SPAs 0 … `n_spas` − 1, SPA by SPA.
fn plot(title: &str, series: &[PlotSeries], n_spas: usize, min: f64, max: f64) -> Value {
    let paths: Vec<Value> = (0..n_spas)
        .flat_map(|i| series.iter().map(move |s| path(i, s)))
        .collect();
    json!({
        "title": title,
        "paths": paths,
        "showXAxisLabels": true,
        "showYAxisLabels": true,
        "showLegend": true,
        "legendDisplay": "left",
        "showPlotValuesInLegend": true,
        "isSynced": true,
        "xAxisVal": "timestamp",
        "minYValue": min,
        "maxYValue": max,
        "sidebarDimension": 240,
    })
}

/// The 3D panel: `/rispa/scene` seen from above in the `rispa` frame, on a 10 mm grid.
fn ring_panel() -> Value {
    json!({
        "cameraState": {
            "perspective": false,
            "distance": 0.14,
            "phi": 0,
            "thetaOffset": 90,
            "targetOffset": [0, 0, 0],
            "target": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.001,
            "far": 10
        },
        "followMode": "follow-pose",
        "followTf": "rispa",
        "scene": { "enableStats": false, "backgroundColor": "#ffffff", "labelScaleFactor": 1 },
        "transforms": {},
        "topics": { "/rispa/scene": { "visible": true } },
        "layers": {
            "grid-rispa": {
                "visible": true,
                "frameLocked": true,
                "label": "Grid (10 mm)",
                "instanceId": "grid-rispa",
                "layerId": "foxglove.Grid",
                "frameId": "rispa",
                "size": 0.06,
                "divisions": 6,
                "lineWidth": 0.5,
                "color": "#bbbbbb",
                "position": [0, 0, -0.001],
                "rotation": [0, 0, 0],
                "order": 1
            }
        },
        "publish": { "type": "point", "poseTopic": "/move_base_simple/goal", "pointTopic": "/clicked_point", "poseEstimateTopic": "/initialpose", "poseEstimateXDeviation": 0.5, "poseEstimateYDeviation": 0.5, "poseEstimateThetaDeviation": 0.26179939 },
        "imageMode": {}
    })
}

/// Where the panels go: the ring on the left; the occlusion, the pressure and the log stacked on the right.
fn panel_tree() -> Value {
    json!({
        "first": "3D!rispa-ring",
        "second": {
            "first": "Plot!rispa-occlusion",
            "second": {
                "first": "Plot!rispa-pressure",
                "second": "RosOut!rispa-log",
                "direction": "column",
                "splitPercentage": 70
            },
            "direction": "column",
            "splitPercentage": 50
        },
        "direction": "row",
        "splitPercentage": 45
    })
}

/// The layout for rings of `n_spas` SPAs.
///
/// # Errors
/// [`Error::Options`] for 0 or more than [`MAX_LAYOUT_SPAS`] SPAs.
pub fn foxglove_layout(n_spas: usize) -> Result<Value> {
    if !(1..=MAX_LAYOUT_SPAS).contains(&n_spas) {
        return Err(Error::Options(format!(
            "--spas {n_spas} is not allowed: a layout plots 1 … {MAX_LAYOUT_SPAS} SPAs"
        )));
    }
    let occlusion = plot(
        "occlusion (ratio, 0 relaxed … 1 closed)",
        &OCCLUSION_SERIES,
        n_spas,
        0.0,
        1.05,
    );
    let pressure = plot("pressure (kPa)", &PRESSURE_SERIES, n_spas, -85.0, 145.0);
    Ok(json!({
        "configById": {
            "3D!rispa-ring": ring_panel(),
            "Plot!rispa-occlusion": occlusion,
            "Plot!rispa-pressure": pressure,
            "RosOut!rispa-log": {
                "searchTerms": [],
                "minLogLevel": 1,
                "topicToRender": "/rispa/log"
            }
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": { "speed": 1 },
        "layout": panel_tree()
    }))
}

/// The layout as a front end asks for it.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutRequest {
    /// The `.json` file to write.
    pub output: PathBuf,
    /// SPAs to plot.
    pub n_spas: usize,
}

impl LayoutRequest {
    /// Writes the layout; returns the number of plotted series.
    ///
    /// # Errors
    /// [`Error::FigureOutput`] for an output that is not a `.json` name in an
    /// existing directory, [`foxglove_layout`]'s errors, write errors.
    pub fn run(&self) -> Result<usize> {
        if !has_extension(&self.output, "json") {
            return Err(Error::FigureOutput {
                path: self.output.clone(),
                why: "give a .json file name (Foxglove imports layouts as JSON)".into(),
            });
        }
        check_output(&self.output)?;
        let layout = foxglove_layout(self.n_spas)?;
        let text = serde_json::to_string_pretty(&layout)
            .map_err(|e| Error::Figure(format!("the layout cannot be written as JSON: {e}")))?;
        write_output(&self.output, format!("{text}\n").as_bytes())?;
        let series = ["Plot!rispa-occlusion", "Plot!rispa-pressure"]
            .iter()
            .map(|id| {
                layout["configById"][id]["paths"]
                    .as_array()
                    .map_or(0, Vec::len)
            })
            .sum();
        Ok(series)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_panel_of_the_layout_is_configured_and_plots_every_spa() {
        let layout = foxglove_layout(5).unwrap();
        let configs = layout["configById"].as_object().unwrap();
        fn ids(node: &Value, out: &mut Vec<String>) {
            match node {
                Value::String(id) => out.push(id.clone()),
                Value::Object(split) => {
                    ids(&split["first"], out);
                    ids(&split["second"], out);
                }
                _ => panic!("not a layout node: {node}"),
            }
        }
        let mut placed = Vec::new();
        ids(&layout["layout"], &mut placed);
        assert_eq!(placed.len(), configs.len());
        assert!(placed.iter().all(|id| configs.contains_key(id)));
        let occlusion = layout["configById"]["Plot!rispa-occlusion"]["paths"]
            .as_array()
            .unwrap();
        assert_eq!(occlusion.len(), 5 * 4);
        assert!(occlusion
            .iter()
            .any(|p| p["value"] == "/rispa/sensors.occlusion[4]"));
        assert_eq!(
            layout["configById"]["3D!rispa-ring"]["topics"]["/rispa/scene"]["visible"],
            true
        );
        assert!(foxglove_layout(0).is_err());
        assert!(foxglove_layout(MAX_LAYOUT_SPAS + 1).is_err());
    }
}
