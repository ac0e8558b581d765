//! The recordings' layouts (Rerun blueprints), one per kind of result, so the viewer opens on a
//! designed screen instead of its own heuristics:
//!
//! - [`run`]: the limb large on the left with its colour bar and the summary; on the right one
//!   plot per bladder quantity with every bladder on it (and the veins' tissue pressure);
//! - [`optimisation`]: the progress on `iteration`, each target's achieved against target
//!   curve, and the design variables;
//! - [`sweep`]: one plot per figure over `case` with every bladder on it, the parameters, and
//!   the case table.
//!
//! The views gather entities by query (`+ /bladders/p/**`: the entity holding every bladder's
//! pressure), so a plot shows all bladders without the user's help; [`crate::paths`] names what
//! they gather. A recording carries its blueprint as the default and the active one ([`send`]):
//! all cuffsim recordings share one application id, and a layout kept from another kind of
//! recording would not fit. The viewer plots every view against the one timeline selected in
//! its time panel, so an optimisation (two timelines) gets a tab per timeline.

use crate::error::RecordError;
use crate::paths;
use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, DataframeView, Grid, Horizontal, SelectionPanel,
    Spatial2DView, Spatial3DView, Tabs, TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};

/// A blueprint and the view properties the SDK's builders do not set (the 3D view's camera):
/// each an archetype logged at `view/<id>/<archetype name>` in the blueprint's store, where the
/// viewer reads a view's properties.
pub struct Layout {
    /// The containers and views.
    pub blueprint: Blueprint,
    /// (the view's blueprint path, the property's archetype name, the property).
    pub properties: Vec<(String, &'static str, Box<dyn rerun::AsComponents>)>,
}

impl From<Blueprint> for Layout {
    fn from(blueprint: Blueprint) -> Self {
        Layout {
            blueprint,
            properties: Vec::new(),
        }
    }
}

/// Send `layout` to `rec` as its default and active blueprint. The blueprint is first written to
/// memory (its store id is made there), its properties are appended to it in that store, and
/// the whole is sent with one activation, so the viewer never shows a half-made layout.
pub fn send(rec: &rerun::RecordingStream, layout: &Layout) -> Result<(), RecordError> {
    use rerun::log::{Chunk, LogMsg, RowId};
    let app = rec
        .store_info()
        .map(|i| i.application_id().clone())
        .ok_or_else(|| RecordError::stream("the recording has no application id"))?;
    let (memory, storage) = rerun::RecordingStreamBuilder::new(app)
        .memory()
        .map_err(RecordError::stream)?;
    let activation = rerun::blueprint::BlueprintActivation {
        make_active: true,
        make_default: true,
    };
    layout
        .blueprint
        .send(&memory, activation)
        .map_err(RecordError::stream)?;
    memory.flush_blocking().map_err(RecordError::stream)?;
    let mut messages = Vec::new();
    let mut command = None;
    for m in storage.take() {
        match m {
            LogMsg::BlueprintActivationCommand(c) => command = Some(c),
            m if m.store_id().kind() == rerun::external::re_log_types::StoreKind::Blueprint => {
                messages.push(m)
            }
            _ => {}
        }
    }
    let command = command.ok_or_else(|| RecordError::stream("the blueprint was not activated"))?;
    let timepoint = rerun::TimePoint::default().with(rerun::Timeline::new_sequence("blueprint"), 0);
    for (view, name, property) in &layout.properties {
        let chunk = Chunk::builder(format!("{view}/{name}"))
            .with_archetype(RowId::new(), timepoint.clone(), property.as_ref())
            .build()
            .map_err(RecordError::stream)?;
        messages.push(LogMsg::ArrowMsg(
            command.blueprint_id.clone(),
            chunk.to_arrow_msg().map_err(RecordError::stream)?,
        ));
    }
    rec.send_blueprint(messages, command);
    Ok(())
}

/// A view's path in the blueprint store (`view/<id>`), where its properties go.
fn view_path(view: &rerun::blueprint::View) -> String {
    view.blueprint_path()
        .to_string()
        .trim_start_matches('/')
        .to_string()
}

/// The query of an entity and everything under it.
fn subtree(path: &str) -> String {
    format!("+ /{path}/**")
}

/// A time-series view of the subtrees `paths`.
fn plot(title: &str, paths: &[String]) -> ContainerLike {
    TimeSeriesView::new(title)
        .with_origin("/")
        .with_contents(paths.iter().map(|p| subtree(p)))
        .into()
}

/// The panels: the blueprint tree and the selection collapsed (the views fill the window), the
/// time panel open (its cursor drives the 3D limb), on `timeline` when given (else the
/// viewer's choice: the recording's only timeline, or its first).
fn with_panels(root: impl Into<ContainerLike>, timeline: Option<&str>) -> Blueprint {
    let time = TimePanel::new().with_state(PanelState::Expanded);
    Blueprint::new(root)
        .with_auto_views(false)
        .with_auto_layout(false)
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(match timeline {
            Some(t) => time.with_timeline(t),
            None => time,
        })
}

/// What a single run's recording holds.
#[derive(Debug, Clone, Copy)]
pub struct RunLayout {
    /// The limb's length and largest radius, m, when a limb surface was logged (the 3D view,
    /// its camera and its colour bar); None: no limb.
    pub limb_m: Option<[f64; 2]>,
    /// Vein series were logged.
    pub veins: bool,
    /// Vein lines' flow was logged (`[veins]`).
    pub vein_flow: bool,
}

/// A single run: left, the 3D limb (large), the colour bar of its displacement and the summary;
/// right, bladder pressure, contact pressure, skin displacement and mass flow, each with every
/// bladder, and the veins' mean tissue pressure where there are veins.
pub fn run(layout: RunLayout) -> Layout {
    let mut plots: Vec<ContainerLike> = paths::BLADDER_QUANTITIES
        .iter()
        .map(|q| plot(q.title, &[paths::bladder_quantity(q.key)]))
        .collect();
    if layout.veins {
        plots.push(plot(
            paths::VEIN_PRESSURE_TITLE,
            &[paths::VEIN_SERIES.to_string()],
        ));
    }
    let mut properties: Vec<(String, &'static str, Box<dyn rerun::AsComponents>)> = Vec::new();
    if layout.vein_flow {
        plots.push(plot(
            paths::VEIN_VELOCITY_TITLE,
            &[paths::VEIN_VELOCITY.to_string()],
        ));
        // The veins alone (inside the limb view the skin hides them), with the bands.
        let veins: ContainerLike = Spatial3DView::new(paths::VEIN_LINES_TITLE)
            .with_origin(format!("/{}", paths::LIMB))
            .with_contents([subtree(paths::VEIN_LINES), subtree("limb/bands")])
            .into();
        if let (ContainerLike::View(view), Some([length, radius])) = (&veins, layout.limb_m) {
            properties.push((
                view_path(view),
                "EyeControls3D",
                Box::new(side_on_eye(length, radius)),
            ));
        }
        plots.push(veins);
    }
    let summary: ContainerLike = TextDocumentView::new("summary")
        .with_origin(format!("/{}", paths::SUMMARY))
        .with_contents([subtree(paths::SUMMARY)])
        .into();
    let left: ContainerLike = if let Some([length, radius]) = layout.limb_m {
        let limb: ContainerLike = Spatial3DView::new("limb")
            .with_origin(format!("/{}", paths::LIMB))
            .with_contents([subtree(paths::LIMB), format!("- /{}/**", paths::COLOUR_BAR)])
            .into();
        if let ContainerLike::View(view) = &limb {
            properties.push((
                view_path(view),
                "EyeControls3D",
                Box::new(side_on_eye(length, radius)),
            ));
        }
        let bar: ContainerLike = Spatial2DView::new("skin displacement |u| (mm)")
            .with_origin(format!("/{}", paths::COLOUR_BAR))
            .with_contents([subtree(paths::COLOUR_BAR)])
            .into();
        Vertical::new([
            limb,
            Horizontal::new([bar, summary])
                .with_column_shares([0.3, 0.7])
                .into(),
        ])
        .with_row_shares([0.72, 0.28])
        .into()
    } else {
        summary
    };
    // Two plots a row: each tall enough for the legend of six bladders.
    let right: ContainerLike = Grid::new(plots).with_grid_columns(2).into();
    Layout {
        blueprint: with_panels(
            Horizontal::new([left, right]).with_column_shares([0.45, 0.55]),
            None,
        ),
        properties,
    }
}

/// The 3D camera: the limb (z from 0 to `length`) standing, seen from the front (-y) a little
/// from the right and above, far enough for the whole length to fit the view's height at the
/// viewer's field of view.
fn side_on_eye(
    length: f64,
    radius: f64,
) -> rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D {
    let target = [0.0, 0.0, 0.5 * length];
    let distance = 0.95 * length + 1.5 * radius;
    let (dx, dy, dz): (f64, f64, f64) = (0.35, -1.0, 0.3);
    let n: f64 = (dx * dx + dy * dy + dz * dz).sqrt();
    let eye = [
        target[0] + distance * dx / n,
        target[1] + distance * dy / n,
        target[2] + distance * dz / n,
    ];
    rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D::new()
        .with_position(eye.map(|c| c as f32))
        .with_look_target(target.map(|c| c as f32))
        .with_eye_up([0.0f32, 0.0, 1.0])
}

/// One target of an optimisation: its label (`pc1`) and its plot's title.
#[derive(Debug, Clone)]
pub struct TargetPlot {
    /// The series label, as in `fit/<label>`.
    pub label: String,
    /// The plot's title, with the unit.
    pub title: String,
}

/// A plot of named entities, one line each (a group of design variables; one figure of a
/// sweep, a line per bladder).
#[derive(Debug, Clone)]
pub struct EntitiesPlot {
    /// The plot's title, with the unit.
    pub title: String,
    /// The entities' paths.
    pub paths: Vec<String>,
}

impl EntitiesPlot {
    /// Add `path` to the plot titled `title` in `plots`, or start that plot (plots keep the
    /// order their first entity came in).
    pub fn gather(plots: &mut Vec<EntitiesPlot>, title: String, path: String) {
        match plots.iter_mut().find(|p| p.title == title) {
            Some(p) => p.paths.push(path),
            None => plots.push(EntitiesPlot {
                title,
                paths: vec![path],
            }),
        }
    }

    fn view(&self) -> ContainerLike {
        TimeSeriesView::new(self.title.as_str())
            .with_origin("/")
            .with_contents(self.paths.iter().map(|p| format!("+ /{p}")))
            .into()
    }
}

/// An optimisation, in two tabs, because the viewer plots every view against one timeline:
/// "progress" on `iteration` (objective, trust radius, largest violation and the targets' rms
/// mismatch; the design variables, one plot per group), open first with the time panel on
/// `iteration`; and "fit at the optimum" on `sim_time` (each target's achieved against its
/// target curve), shown when the user picks `sim_time` in the time panel.
pub fn optimisation(targets: &[TargetPlot], variables: &[EntitiesPlot]) -> Layout {
    let progress: Vec<ContainerLike> = [
        ("objective", paths::OBJECTIVE),
        ("trust radius (scaled design units)", paths::TRUST_RADIUS),
        (
            "largest relative constraint violation",
            paths::MAX_VIOLATION,
        ),
        ("rms mismatch per target (mmHg)", paths::MISMATCH),
    ]
    .iter()
    .map(|(title, path)| plot(title, &[path.to_string()]))
    .collect();
    let design: Vec<ContainerLike> = variables.iter().map(EntitiesPlot::view).collect();
    let fits: Vec<ContainerLike> = targets
        .iter()
        .map(|t| plot(&t.title, &[paths::fit(&t.label)]))
        .collect();
    let columns = (fits.len() as f64).sqrt().ceil().max(1.0) as u32;
    let progress_tab: ContainerLike = Horizontal::new([
        Grid::new(progress).with_grid_columns(2).into(),
        Vertical::new(design).into(),
    ])
    .with_column_shares([0.6, 0.4])
    .with_name(PROGRESS_TAB)
    .into();
    let fit_tab: ContainerLike = Grid::new(fits)
        .with_grid_columns(columns)
        .with_name(FIT_TAB)
        .into();
    with_panels(Tabs::new([progress_tab, fit_tab]), Some(paths::ITERATION)).into()
}

/// The optimisation's tab of its progress.
pub const PROGRESS_TAB: &str = "progress (timeline: iteration)";
/// The optimisation's tab of the optimum's curves.
pub const FIT_TAB: &str = "fit at the optimum (timeline: sim_time)";

/// A sweep: the figures over `case` in a grid (every bladder on each), the parameters, and the
/// case table (every parameter and figure of every case, the viewer's dataframe).
pub fn sweep(figures: &[EntitiesPlot]) -> Layout {
    let mut plots: Vec<ContainerLike> = figures.iter().map(EntitiesPlot::view).collect();
    plots.push(plot("parameters", &[paths::CASE_PARAMETERS.to_string()]));
    let columns = (plots.len() as f64).sqrt().ceil() as u32;
    let table: ContainerLike = DataframeView::new("cases")
        .with_origin(format!("/{}", paths::CASES))
        .with_contents([subtree(paths::CASES)])
        .into();
    // The table's rows are the cases: without its timeline the view has none to show.
    let mut properties: Vec<(String, &'static str, Box<dyn rerun::AsComponents>)> = Vec::new();
    if let ContainerLike::View(view) = &table {
        properties.push((
            view_path(view),
            "DataframeQuery",
            Box::new(
                rerun::external::re_sdk_types::blueprint::archetypes::DataframeQuery::new()
                    .with_timeline(paths::CASE),
            ),
        ));
    }
    Layout {
        blueprint: with_panels(
            Horizontal::new([Grid::new(plots).with_grid_columns(columns).into(), table])
                .with_column_shares([0.68, 0.32]),
            None,
        ),
        properties,
    }
}
