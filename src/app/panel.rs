//! The explorer's control panel (egui): run controls, readout, scene parameters with rebuild,
//! view settings, captures and the live plots. It edits the [`Explorer`]'s settings in place
//! and returns the [`Action`]s its buttons ask for; it draws nothing else.

use egui_plot::{Corner, HLine, Legend, Line, Plot, PlotPoints, VLine};

use super::state::{Action, Explorer, StepsMode, MAX_STEPS_PER_FRAME};
use crate::render::{ColorMode, Preset};

/// Width of the panel, points.
pub const PANEL_WIDTH: f32 = 340.0;

fn range_unit(mode: ColorMode) -> &'static str {
    match mode {
        ColorMode::Body => "",
        ColorMode::Speed => "m/s",
        ColorMode::Kinetic => "J",
        ColorMode::Displacement => "mm",
        ColorMode::Damage => "broken bonds",
    }
}

/// Draws the panel on the left of the window's root `ui`; returns the actions asked for this
/// frame and the rectangle left for the view (points).
pub fn show(root: &mut egui::Ui, ex: &mut Explorer) -> (Vec<Action>, egui::Rect) {
    let mut actions = Vec::new();
    egui::Panel::left("controls").resizable(false).exact_size(PANEL_WIDTH).show(root, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| {
            ui.heading(format!("crater · {}", ex.scene.name));
            if ex.is_replay() {
                replay_controls(ui, ex, &mut actions);
            } else {
                run_controls(ui, ex, &mut actions);
            }
            ui.separator();
            readout(ui, ex);
            if let Some(e) = &ex.error {
                ui.colored_label(egui::Color32::from_rgb(255, 110, 90), format!("error: {e}"));
            }
            if let Some(s) = &ex.status {
                ui.label(egui::RichText::new(s).italics());
            }
            for w in &ex.scene.warnings {
                ui.colored_label(egui::Color32::from_rgb(240, 200, 90), format!("warning: {w}"));
            }
            ui.separator();
            plots(ui, ex);
            egui::CollapsingHeader::new("Scene").default_open(true).show(ui, |ui| scene_params(ui, ex, &mut actions));
            egui::CollapsingHeader::new("View").default_open(true).show(ui, |ui| view_settings(ui, ex, &mut actions));
            egui::CollapsingHeader::new("Capture").default_open(true).show(ui, |ui| capture(ui, ex, &mut actions));
            ui.small(if ex.is_replay() {
                "keys: space play/pause · . next frame · , previous frame · r first frame · 1 2 3 presets · f refit · p save view · v record"
            } else {
                "keys: space play/pause · . step · r reset · 1 2 3 presets · f refit · p save view · v record"
            });
        });
    });
    (actions, root.available_rect_before_wrap())
}

fn run_controls(ui: &mut egui::Ui, ex: &mut Explorer, actions: &mut Vec<Action>) {
    ui.horizontal(|ui| {
        if ui.button(if ex.playing { "Pause" } else { "Play" }).clicked() {
            actions.push(Action::TogglePlay);
        }
        if ui.button("Step").on_hover_text("one simulation step").clicked() {
            actions.push(Action::Step);
        }
        if ui.button("Reset").on_hover_text("restart this scene from t = 0").clicked() {
            actions.push(Action::Reset);
        }
    });
    ui.horizontal(|ui| {
        ui.label("steps per frame");
        let mut auto = ex.steps_mode == StepsMode::Auto;
        if ui
            .checkbox(&mut auto, "auto")
            .on_hover_text("fits the steps to what each frame leaves (the window aims at 12.5 fps)")
            .changed()
        {
            ex.steps_mode = if auto { StepsMode::Auto } else { StepsMode::Fixed(ex.stats.auto_steps.max(1)) };
        }
        match &mut ex.steps_mode {
            StepsMode::Fixed(n) => {
                ui.add(egui::DragValue::new(n).range(1..=MAX_STEPS_PER_FRAME).speed(1.0));
            }
            StepsMode::Auto => {
                ui.label(format!("{}", ex.stats.auto_steps));
            }
        }
    });
    ui.checkbox(&mut ex.pause_at_stop, "pause when the scene's stop rule is met");
}

/// A replay's timeline: play / pause, frame steps, the slider over the recorded frames and the
/// playback rate.
fn replay_controls(ui: &mut egui::Ui, ex: &mut Explorer, actions: &mut Vec<Action>) {
    let playing = ex.playing;
    let Some(p) = ex.player_mut() else { return };
    let last = p.frames() - 1;
    ui.horizontal(|ui| {
        if ui.button(if playing { "Pause" } else { "Play" }).clicked() {
            actions.push(Action::TogglePlay);
        }
        if ui.button("|<").on_hover_text("the first frame").clicked() {
            actions.push(Action::Reset);
        }
        if ui.button("<").on_hover_text("one recorded frame back").clicked() {
            actions.push(Action::StepBack);
        }
        if ui.button(">").on_hover_text("one recorded frame on").clicked() {
            actions.push(Action::Step);
        }
        if ui.button(">|").on_hover_text("the last frame").clicked() {
            p.seek(last);
        }
    });
    let mut k = p.wanted;
    let slider = egui::Slider::new(&mut k, 0..=last).text("frame").clamping(egui::SliderClamping::Always);
    if ui.add(slider).changed() {
        p.seek(k);
    }
    ui.horizontal(|ui| {
        ui.label("rate");
        ui.add(egui::DragValue::new(&mut p.rate).range(crate::replay::player::RATES).speed(0.2).suffix(" frames/s"));
    });
    ui.small(format!("recorded frames, read in the background; {} of {} cached", p.cached(), p.cache_capacity()));
}

fn readout(ui: &mut egui::Ui, ex: &Explorer) {
    if ex.is_replay() {
        return replay_readout(ui, ex);
    }
    let d = ex.latest();
    let reference = match ex.reference_h_over_d() {
        Some(r) => format!("{r:.3} (stand-in)"),
        None => "outside the stand-in's B range".to_string(),
    };
    let stopped = match ex.stopped {
        Some((r, t)) => format!("{r:?} at {t:.2} µs"),
        None => "not yet".into(),
    };
    egui::Grid::new("readout").num_columns(2).striped(true).show(ui, |ui| {
        let mut row = |k: &str, v: String| {
            ui.label(k);
            ui.monospace(v);
            ui.end_row();
        };
        row("time", format!("{:.3} µs", ex.time_us()));
        row("step", format!("{}", ex.steps()));
        row("depth", format!("{:.2} mm", d.depth_mm));
        row("h/d", format!("{:.3}", d.h_over_d));
        row("reference h/d", reference);
        row("front", format!("{:.2} mm ({:.3} d)", d.front_mm, d.front_over_d));
        row("B", format!("{:.2}", ex.b()));
        row("N", format!("{} ({} ball)", ex.n_particles(), ex.setup.info.ball_particles));
        row("escaped", format!("{}", d.escaped));
        row("stop rule", stopped);
        row("fps", format!("{:.1}", ex.stats.fps));
        row("view fps", format!("{:.1}", ex.stats.view_fps));
        row("particle-steps/s", format!("{:.3e}", ex.stats.particle_steps_per_s));
    });
    ui.label(format!("adapter: {}", ex.context().adapter_name()));
}

fn replay_readout(ui: &mut egui::Ui, ex: &Explorer) {
    let Some(p) = ex.player() else { return };
    let d = ex.latest();
    let (n, lost) = p.particles_shown();
    let analysing = ex.depth_source.is_none();
    egui::Grid::new("readout").num_columns(2).striped(true).show(ui, |ui| {
        let mut row = |k: &str, v: String| {
            ui.label(k);
            ui.monospace(v);
            ui.end_row();
        };
        row("time", format!("{:.3} µs", ex.time_us()));
        row("step", format!("{}", ex.steps()));
        row("frame", format!("{} (0 to {})", p.shown().unwrap_or(0), p.frames() - 1));
        if analysing {
            row("h/d", "analysing the frames…".into());
        } else {
            row("depth", format!("{:.2} mm", d.depth_mm));
            row("h/d", format!("{:.3}", d.h_over_d));
            row("front", format!("{:.2} mm ({:.3} d)", d.front_mm, d.front_over_d));
            row("escaped", format!("{}", d.escaped));
        }
        row("B", format!("{:.2}", ex.b()));
        row(
            "N",
            if lost > 0 {
                format!("{n} ({lost} lost)")
            } else {
                format!("{n} ({} ball)", ex.setup.info.ball_particles)
            },
        );
        row("last seek", p.last_seek_s.map_or("-".into(), |s| format!("{:.0} ms", s * 1e3)));
        row("fps", format!("{:.1}", ex.stats.fps));
        row("view fps", format!("{:.1}", ex.stats.view_fps));
    });
    ui.label(format!("recording: {}", p.recording.source.display()));
    ui.label(format!("depth from {}", ex.depth_source.as_deref().unwrap_or("the frames (analysing…)")));
    ui.label(format!("adapter: {}", ex.context().adapter_name()));
}

fn plots(ui: &mut egui::Ui, ex: &Explorer) {
    let depth: Vec<[f64; 2]> = ex.samples.iter().map(|s| [s.time_us, s.h_over_d]).collect();
    let front: Vec<[f64; 2]> = ex.samples.iter().map(|s| [s.time_us, s.front_over_d.max(0.0)]).collect();
    let reference = ex.reference_h_over_d();
    ui.label("crater depth h/d against t, µs");
    Plot::new("depth")
        .height(170.0)
        .legend(Legend::default().position(Corner::RightBottom))
        .include_y(0.0)
        .include_y(reference.unwrap_or(0.0) * 1.25)
        .allow_scroll(false)
        .show(ui, |p| {
            p.line(Line::new("h/d", PlotPoints::from(depth)));
            p.line(Line::new("front / d", PlotPoints::from(front)));
            if let Some(r) = reference {
                // The plot is narrow: a short label (the readout above says "stand-in" too).
                p.hline(HLine::new(format!("stand-in h/d, B = {:.1}", ex.b()), r));
            }
            // Unnamed, so the legend stays short; the marks are listed under the plot.
            for m in &ex.marks {
                let mark = VLine::new("", m.time_us).color(egui::Color32::from_gray(150));
                p.vline(mark.style(egui_plot::LineStyle::dashed_loose()));
            }
            if ex.is_replay() {
                p.vline(VLine::new("", ex.time_us()).color(egui::Color32::from_rgb(240, 200, 90)).width(2.0));
            }
        });
    if !ex.marks.is_empty() {
        let names: Vec<String> = ex.marks.iter().map(|m| format!("{} {:.1} µs", m.name, m.time_us)).collect();
        let cursor = if ex.is_replay() { " · yellow: the frame shown" } else { "" };
        ui.small(format!("dashed: {}{cursor}", names.join(" · ")));
    }
    if ex.samples.iter().any(|s| s.kinetic_j.is_some()) {
        let pick = |f: fn(&crate::run::DepthSample) -> Option<f64>| -> Vec<[f64; 2]> {
            ex.samples.iter().filter_map(|s| f(s).map(|v| [s.time_us, v])).collect()
        };
        ui.label("energy, J, against t, µs");
        Plot::new("energy")
            .height(170.0)
            .legend(Legend::default().position(Corner::RightBottom))
            .allow_scroll(false)
            .show(ui, |p| {
                p.line(Line::new("kinetic", PlotPoints::from(pick(|s| s.kinetic_j))));
                p.line(Line::new("potential", PlotPoints::from(pick(|s| s.potential_j))));
                p.line(Line::new("total", PlotPoints::from(pick(|s| Some(s.kinetic_j? + s.potential_j?)))));
            });
    }
}

fn scene_params(ui: &mut egui::Ui, ex: &mut Explorer, actions: &mut Vec<Action>) {
    if ex.is_replay() {
        let p = &ex.scene.projectile;
        ui.label(format!(
            "{} ball of {:.2} mm at {} m/s, {}° from the normal, into {}, {} particles",
            p.metal.name,
            p.diameter_mm,
            p.speed_m_s,
            p.angle_deg,
            ex.scene.target.metal.name,
            ex.setup.system.pos.len()
        ));
        ui.small("a recording's scene is fixed: its values cannot be edited here; run the scene again with others");
        return;
    }
    let d_mm = ex.scene.projectile.diameter_mm;
    let p = &mut ex.params;
    egui::Grid::new("params").num_columns(2).show(ui, |ui| {
        ui.label("ball metal");
        egui::ComboBox::from_id_salt("metal").selected_text(p.metal.clone()).show_ui(ui, |ui| {
            for m in &ex.metals {
                ui.selectable_value(&mut p.metal, m.clone(), m);
            }
        });
        ui.end_row();
        ui.label("plate metal");
        egui::ComboBox::from_id_salt("target_metal").selected_text(p.target_metal.clone()).show_ui(ui, |ui| {
            for m in &ex.metals {
                ui.selectable_value(&mut p.target_metal, m.clone(), m);
            }
        });
        ui.end_row();
        ui.label("speed");
        ui.add(egui::DragValue::new(&mut p.speed_m_s).range(1.0..=20000.0).speed(5.0).suffix(" m/s"));
        ui.end_row();
        ui.label("angle from the normal");
        ui.add(egui::DragValue::new(&mut p.angle_deg).range(0.0..=80.0).speed(0.5).suffix("°"));
        ui.end_row();
        ui.label("ball particles");
        ui.add(egui::DragValue::new(&mut p.particles).range(13..=50_000_000).speed(5.0));
        ui.end_row();
        ui.label("plate width");
        ui.add(egui::DragValue::new(&mut p.width_mm).range(2.0 * d_mm..=1e6).speed(0.2).suffix(" mm"));
        ui.end_row();
        ui.label("plate thickness");
        ui.add(egui::DragValue::new(&mut p.thickness_mm).range(d_mm..=1e6).speed(0.2).suffix(" mm"));
        ui.end_row();
    });
    ui.checkbox(&mut p.energy, "energy effect (energy plot)");
    let changed = ex.params_changed();
    let label = if changed { "Rebuild (restarts the run) *" } else { "Rebuild (restarts the run)" };
    if ui.button(label).clicked() {
        actions.push(Action::Rebuild);
    }
}

fn view_settings(ui: &mut egui::Ui, ex: &mut Explorer, actions: &mut Vec<Action>) {
    // A manual range starts from the one in use.
    let range_now = ex.range_physical();
    let v = &mut ex.view;
    ui.horizontal(|ui| {
        ui.label("colour");
        let before = v.color;
        egui::ComboBox::from_id_salt("color").selected_text(format!("{:?}", v.color).to_lowercase()).show_ui(
            ui,
            |ui| {
                for m in [ColorMode::Body, ColorMode::Speed, ColorMode::Kinetic, ColorMode::Displacement] {
                    ui.selectable_value(&mut v.color, m, format!("{m:?}").to_lowercase());
                }
            },
        );
        if v.color != before {
            v.range = None;
        }
    });
    if v.color != ColorMode::Body {
        ui.horizontal(|ui| {
            let mut auto = v.range.is_none();
            if ui.checkbox(&mut auto, "auto range").changed() {
                v.range = if auto { None } else { Some(range_now) };
            }
            if let Some((lo, hi)) = &mut v.range {
                let unit = range_unit(v.color);
                let speed = ((*hi - *lo).abs() * 0.005).max(1e-9);
                ui.add(egui::DragValue::new(lo).speed(speed));
                ui.label("to");
                ui.add(egui::DragValue::new(hi).speed(speed));
                ui.label(unit);
                if *hi <= *lo {
                    *hi = *lo + speed.max(1e-6);
                }
            }
        });
    }
    ui.horizontal(|ui| {
        ui.checkbox(&mut v.cut, "cut-away");
        let half = 0.5 * ex.scene.target.width_mm;
        ui.add_enabled(v.cut, egui::Slider::new(&mut v.cut_offset_mm, -half..=half).suffix(" mm"));
    });
    ui.horizontal(|ui| {
        ui.label("camera");
        for (p, name) in [(Preset::Section, "section"), (Preset::Oblique, "oblique"), (Preset::Top, "top")] {
            if ui.selectable_label(v.preset == p, name).clicked() {
                actions.push(Action::Preset(p));
            }
        }
        if ui.button("refit").clicked() {
            actions.push(Action::Refit);
        }
    });
    ui.horizontal(|ui| {
        ui.label("resolution");
        ui.add(egui::Slider::new(&mut ex.render_scale, 0.25..=1.0).fixed_decimals(2))
            .on_hover_text("of the window's pixels; lower draws faster on a software adapter");
    });
    ui.small("left drag orbits · right/middle drag pans · wheel zooms · double-click refits");
}

fn capture(ui: &mut egui::Ui, ex: &mut Explorer, actions: &mut Vec<Action>) {
    ui.horizontal(|ui| {
        if ui.button("Save view (PNG)").clicked() {
            actions.push(Action::SaveView);
        }
        let rec = ex.is_recording();
        if ui.button(if rec { "Stop recording" } else { "Record" }).clicked() {
            actions.push(Action::ToggleRecord);
        }
    });
    if ex.is_replay() {
        ui.small("recording takes each recorded frame as it is shown: play to take them all");
        ui.small(format!("to {}", ex.out_dir.display()));
        return;
    }
    ui.horizontal(|ui| {
        ui.label("every");
        ui.add_enabled(
            !ex.is_recording(),
            egui::DragValue::new(&mut ex.record_every_us).range(1e-4..=1e6).speed(0.01).suffix(" µs"),
        );
        ui.label("of simulated time");
    });
    ui.small(format!("to {}", ex.out_dir.display()));
}
