//! Golden images: a tiny deterministic impact rendered at 160x120 in three views (section by
//! body, speed map, oblique), compared with tests/golden/*.png.
//!
//! Metric: per-channel absolute difference of RGB. A view passes when the mean difference is
//! at most 2.0 (of 255) and at most 1% of pixels differ by more than 48 in any channel. The
//! references were made on lavapipe; another rasteriser may move sphere edges by a pixel, which
//! these bounds allow, while a wrong colour, camera, cut or missing overlay fails them.
//! On failure `-actual` and `-difference` PNGs go to tests/output/ (ignored by git).
//! `CRATER_UPDATE_GOLDEN=1 cargo test --release --test render_golden` rewrites the references.

mod common;

use std::path::{Path, PathBuf};

use common::{gpu, gpu_lock};
use crater::render::job::{still, FrameOptions};
use crater::render::output::{decode_png, encode_png};
use crater::render::{ColorMode, Preset};
use crater::run::DepthSample;
use crater::scene::Scene;
use crater::sim::{setup, Simulation};

const SIZE: [u32; 2] = [160, 120];
const MEAN_LIMIT: f64 = 2.0;
const OUTLIER_DIFF: u8 = 48;
const OUTLIER_SHARE: f64 = 0.01;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

fn compare(name: &str, rgba: &[u8]) -> Result<(), String> {
    let golden = root().join("tests/golden").join(format!("{name}.png"));
    if std::env::var_os("CRATER_UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden, encode_png(rgba, SIZE).unwrap()).unwrap();
        return Ok(());
    }
    let (want, size) =
        decode_png(&golden).map_err(|e| format!("{name}: {e} (regenerate with CRATER_UPDATE_GOLDEN=1)"))?;
    if size != SIZE {
        return Err(format!("{name}: reference is {size:?}, frame is {SIZE:?}"));
    }
    let mut sum = 0u64;
    let mut outliers = 0usize;
    let mut diff = vec![0u8; rgba.len()];
    for (k, (a, b)) in rgba.chunks(4).zip(want.chunks(4)).enumerate() {
        let mut worst = 0u8;
        for c in 0..3 {
            let d = a[c].abs_diff(b[c]);
            sum += d as u64;
            worst = worst.max(d);
            diff[4 * k + c] = d.saturating_mul(4);
        }
        diff[4 * k + 3] = 255;
        if worst > OUTLIER_DIFF {
            outliers += 1;
        }
    }
    let pixels = (SIZE[0] * SIZE[1]) as f64;
    let mean = sum as f64 / (3.0 * pixels);
    let share = outliers as f64 / pixels;
    eprintln!("{name}: mean difference {mean:.3}, {:.2}% of pixels beyond {OUTLIER_DIFF}", 100.0 * share);
    if mean <= MEAN_LIMIT && share <= OUTLIER_SHARE {
        return Ok(());
    }
    let out = root().join("tests/output");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join(format!("{name}-actual.png")), encode_png(rgba, SIZE).unwrap()).unwrap();
    std::fs::write(out.join(format!("{name}-difference.png")), encode_png(&diff, SIZE).unwrap()).unwrap();
    Err(format!(
        "{name}: mean difference {mean:.3} (limit {MEAN_LIMIT}), {:.2}% of pixels beyond {OUTLIER_DIFF} (limit {:.0}%); see tests/output/{name}-actual.png",
        100.0 * share,
        100.0 * OUTLIER_SHARE
    ))
}

#[test]
fn three_views_match_their_references() {
    let _g = gpu_lock();
    // kappa is pinned: the references were made with it, whatever the calibrated default is.
    let sets: Vec<String> =
        // No effects: the references were made on the free plate, before the bundled scenes named
        // the absorbing layer; the renderer, not the physics, is under test here.
        ["projectile.particles=60", "target.width_diameters=3", "target.thickness_diameters=1.5", "model.kappa=0.07", "effects=[]"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let scene = Scene::load(&root().join("scenes/quick.toml"), &sets).unwrap();
    let st = setup::build(&scene).unwrap();
    let ctx = gpu();
    let mut sim = Simulation::new(ctx.clone(), &st.system).unwrap();
    // Into the contact: the ball has started to dig.
    sim.advance(300).unwrap();
    let sample = DepthSample { steps: sim.steps(), time_us: st.units.time_us(sim.time()), ..Default::default() };
    let views = [
        (
            "section-body",
            FrameOptions { size: SIZE, color: ColorMode::Body, camera: Preset::Section, ..Default::default() },
        ),
        (
            "section-speed",
            FrameOptions { size: SIZE, color: ColorMode::Speed, camera: Preset::Section, ..Default::default() },
        ),
        (
            "oblique-body",
            FrameOptions { size: SIZE, color: ColorMode::Body, camera: Preset::Oblique, ..Default::default() },
        ),
    ];
    let mut failures = Vec::new();
    for (name, opts) in views {
        let rgba = still(&ctx, &sim, &scene, &st, &opts, &sample).unwrap();
        assert_eq!(rgba.len(), (4 * SIZE[0] * SIZE[1]) as usize);
        if let Err(e) = compare(name, &rgba) {
            failures.push(e);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_metric_rejects_a_different_picture() {
    // The comparison must be able to fail: a reference compared with a shifted copy of itself.
    if std::env::var_os("CRATER_UPDATE_GOLDEN").is_some() {
        return;
    }
    let golden = root().join("tests/golden/section-body.png");
    let (img, size) = decode_png(&golden).expect("reference present");
    assert_eq!(size, SIZE);
    let row = 4 * SIZE[0] as usize;
    let mut shifted = img[row * 10..].to_vec();
    shifted.extend_from_slice(&img[..row * 10]);
    assert!(compare("section-body", &shifted).is_err(), "a picture shifted by 10 rows passed");
    assert!(compare("section-body", &img).is_ok());
}

/// The culled draw (only surface layers, the cut face and ejecta) gives the same picture as
/// drawing every particle, from fewer instances, in the views and colour modes of the goldens,
/// after the impact has deformed the plate.
#[test]
fn culling_draws_fewer_particles_and_the_same_picture() {
    use crater::render::job::{overlay_for, view_for};
    use crater::render::output::FrameReader;
    use crater::render::Renderer;
    let _g = gpu_lock();
    let sets: Vec<String> =
        ["projectile.particles=300", "target.width_diameters=3", "target.thickness_diameters=1.5", "effects=[]"]
            .iter()
            .map(|s| s.to_string())
            .collect();
    let scene = Scene::load(&root().join("scenes/quick.toml"), &sets).unwrap();
    let st = setup::build(&scene).unwrap();
    let ctx = gpu();
    let mut sim = Simulation::new(ctx.clone(), &st.system).unwrap();
    sim.advance(400).unwrap();
    let n = sim.n_particles();
    let size = [320, 240];
    for (color, camera) in
        [(ColorMode::Body, Preset::Section), (ColorMode::Speed, Preset::Section), (ColorMode::Body, Preset::Oblique)]
    {
        let opts = FrameOptions { size, color, camera, ..Default::default() };
        let view = view_for(&st, &opts);
        let overlay = overlay_for(&scene, &st, &view, size, 0.0, &DepthSample::default());
        let frame = |culling: bool| {
            let mut r = Renderer::new(&ctx, size).unwrap();
            r.culling = culling;
            r.draw(&ctx, &sim, &view, &overlay).unwrap();
            let drawn = r.last_drawn(&ctx).unwrap();
            let mut reader: FrameReader<()> = FrameReader::new(&ctx, size);
            reader.push(&ctx, r.target(), ()).unwrap();
            (reader.take(&ctx).unwrap().unwrap().0, drawn)
        };
        let (all, none) = frame(false);
        let (culled, drawn) = frame(true);
        assert_eq!(none, None);
        let drawn = drawn.expect("a culled frame counts its instances") as usize;
        let differing = all
            .chunks(4)
            .zip(culled.chunks(4))
            .filter(|(a, b)| a[..3].iter().zip(&b[..3]).any(|(x, y)| x.abs_diff(*y) > 48))
            .count();
        let mean = all.iter().zip(&culled).map(|(a, b)| a.abs_diff(*b) as f64).sum::<f64>() / all.len() as f64;
        eprintln!("{color:?} {camera:?}: drew {drawn} of {n} particles; mean difference {mean:.4}, {differing} pixels beyond 48");
        assert!(drawn < n / 2, "culling kept {drawn} of {n}");
        // Measured: mean 0.005, 3 to 5 of 76800 pixels beyond 48 (sphere edges where two
        // spheres meet at nearly the same depth, drawn in another order). A culled particle
        // that shows would leave a hole of ~30 pixels at this size.
        assert!(mean < 0.05 && differing <= 20, "the culled frame differs: mean {mean}, {differing} pixels");
    }
}
