//! The `[output]` and `[render]` tables.

use super::*;

pub(super) fn output(root: &Sec<'_>) -> Result<Output, SceneError> {
    let o = root.sub("output")?;
    o.check_keys(s::OUTPUT_KEYS)?;
    let dir = match o.string("dir")? {
        Some((d, node)) if d.trim().is_empty() => {
            return Err(o.ctx.at(node, "output.dir", "must not be empty; leave the key out for the default".into()));
        }
        Some((d, _)) => Some(PathBuf::from(d)),
        None => None,
    };
    Ok(Output { dir })
}

pub(super) fn render(root: &Sec<'_>) -> Result<Render, SceneError> {
    let r = root.sub("render")?;
    r.check_keys(s::RENDER_KEYS)?;
    let camera = r.choice("camera", s::CAMERAS, "camera preset")?.map_or("section", |c| c.0).to_string();
    let color = r.choice("color", s::COLOR_MODES, "colour mode")?.map_or("body", |c| c.0).to_string();
    let range = match numbers(&r, "range", 2, &s::ANY)? {
        Some(v) if v[1] <= v[0] => {
            let node = r.get("range").expect("range was read");
            return Err(r.ctx.at(
                node,
                "render.range",
                format!("[{}, {}]: the high end must exceed the low end", v[0], v[1]),
            ));
        }
        Some(v) => Some((v[0], v[1])),
        None => None,
    };
    let every_us = r.num("every_us", &s::EVERY_US)?;
    let size = match numbers(&r, "size", 2, &s::FRAME_SIDE)? {
        Some(v) if v.iter().any(|x| x.fract() != 0.0) => {
            let node = r.get("size").expect("size was read");
            return Err(r.ctx.at(node, "render.size", "expected whole numbers of pixels [width, height]".into()));
        }
        Some(v) => [v[0] as u32, v[1] as u32],
        None => s::DEFAULT_FRAME_SIZE,
    };
    let samples = match r.int("samples", &s::SAMPLES)? {
        None => s::DEFAULT_SAMPLES,
        Some(k) => {
            s::samples(k).map_err(|why| r.ctx.at(r.get("samples").expect("samples was read"), "render.samples", why))?
        }
    };
    let cut_on = match r.get("cut") {
        None => true,
        Some(node) => match node.val {
            Val::Bool(b) => b,
            _ => {
                return Err(r.ctx.at(
                    node,
                    "render.cut",
                    format!("expected true or false, found {} {}", node.type_name(), node.show()),
                ))
            }
        },
    };
    let normal = numbers(&r, "cut_normal", 3, &s::ANY)?.unwrap_or(vec![0.0, -1.0, 0.0]);
    if normal.iter().map(|x| x * x).sum::<f64>() == 0.0 {
        let node = r.get("cut_normal").expect("a zero normal was read from the file");
        return Err(r.ctx.at(node, "render.cut_normal", "the normal must not be zero".into()));
    }
    let offset = r.num("cut_offset_mm", &s::CUT_OFFSET_MM)?.unwrap_or(0.0);
    if !cut_on {
        for k in ["cut_normal", "cut_offset_mm"] {
            r.forbid(k, "render.cut is false")?;
        }
    }
    let eye = numbers(&r, "camera_eye_mm", 3, &s::ANY_MM)?;
    let target = numbers(&r, "camera_target_mm", 3, &s::ANY_MM)?;
    let fov = r.num("fov_deg", &s::FOV_DEG)?;
    let explicit_camera = match (eye, target) {
        (Some(e), Some(t)) => {
            if e == t {
                let node = r.get("camera_eye_mm").expect("eye was read");
                return Err(r.ctx.at(node, "render.camera_eye_mm", "the eye must differ from camera_target_mm".into()));
            }
            Some(ExplicitCamera {
                eye_mm: [e[0], e[1], e[2]],
                target_mm: [t[0], t[1], t[2]],
                fov_deg: fov.unwrap_or(s::DEFAULT_FOV_DEG),
            })
        }
        (None, None) => {
            if fov.is_some() {
                r.forbid("fov_deg", "no explicit camera is given (camera_eye_mm and camera_target_mm)")?;
            }
            None
        }
        (Some(_), None) => {
            return Err(r.missing(
                "camera_target_mm",
                "an explicit camera needs both camera_eye_mm and camera_target_mm, [x, y, z] in mm",
            ))
        }
        (None, Some(_)) => {
            return Err(r.missing(
                "camera_eye_mm",
                "an explicit camera needs both camera_eye_mm and camera_target_mm, [x, y, z] in mm",
            ))
        }
    };
    Ok(Render {
        camera,
        explicit_camera,
        color,
        range,
        every_us,
        size,
        samples,
        cut: cut_on.then_some(([normal[0], normal[1], normal[2]], offset)),
    })
}
