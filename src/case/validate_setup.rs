//! Validation of the tank and jet setup sections (the Taylor–Green section is small enough to
//! stay in [`super::validate`]): sizes and lengths against Δ, layers against the kernel support,
//! bodies inside the tank, motion laws, and the particle cap.

use super::jet::Jet;
use super::schema::*;
use super::tank::{BodySpec, Tank};
use super::validate::Checker;
use super::MAX_PARTICLES;
use crate::error::Result;
use crate::motion::{Motion, VelocityTable};
use crate::Vec2;
use std::path::Path;

/// Validates the tank section: sizes, fill height, wall layers, bodies inside the tank, motion
/// laws (a table file is read here, relative to the case file's folder).
pub(super) fn validate_tank(tk: &TankSetup, dx: f64, h: f64, case_path: &Path, chk: &Checker) -> Result<Tank> {
    let [w, ht] = tk.size;
    if !(w.is_finite() && ht.is_finite() && w > 0.0 && ht > 0.0) {
        return Err(chk.bad("setup.size", format!("{:?}", tk.size), "must be two finite numbers > 0 [m]"));
    }
    if w < 2.0 * h || ht < 2.0 * h {
        return Err(chk.bad(
            "setup.size",
            format!("{:?}", tk.size),
            &format!("each side must be at least one kernel support 2h = {}", 2.0 * h),
        ));
    }
    let fill = tk.fill_height.unwrap_or(ht);
    if !(fill > 0.0 && fill <= ht) {
        return Err(chk.bad("setup.fill_height", fill.to_string(), &format!("must lie in (0, setup.size[1] = {ht}]")));
    }
    let min_layers = (2.0 * h / dx - 1e-9).ceil() as u64;
    let layers = tk.wall_layers.unwrap_or(min_layers);
    if layers < min_layers || layers > 20 {
        return Err(chk.bad(
            "setup.wall_layers",
            layers.to_string(),
            &format!("must lie in [⌈2h/dx⌉ = {min_layers}, 20] (fewer layers truncate the fluid's kernel support)"),
        ));
    }
    let velocity = tk.velocity;
    if !(velocity.is_finite() && velocity > 0.0) {
        return Err(chk.bad("setup.velocity", velocity.to_string(), "must be a finite number > 0 [m/s]"));
    }
    let mut walled = [false; 4];
    for s in &tk.walls {
        walled[*s as usize] = true;
    }
    let mut bodies = Vec::new();
    for (k, b) in tk.body.iter().enumerate() {
        let key = |f: &str| format!("setup.body.{k}.{f}");
        if b.name.trim().is_empty() {
            return Err(chk.bad(&key("name"), format!("{:?}", b.name), "must be non-empty"));
        }
        if tk.body[..k].iter().any(|o| o.name == b.name) {
            return Err(chk.bad(&key("name"), format!("{:?}", b.name), "must differ from the other bodies' names"));
        }
        let c = Vec2::new(b.center[0], b.center[1]);
        let half = Vec2::new(b.size[0], b.size[1]) * 0.5;
        if !(half[0] > 0.0 && half[1] > 0.0 && half.iter().all(|v| v.is_finite())) {
            return Err(chk.bad(&key("size"), format!("{:?}", b.size), "must be two finite numbers > 0 [m]"));
        }
        if !(c.iter().all(|v| v.is_finite())
            && c[0] - half[0] > 0.0
            && c[0] + half[0] < w
            && c[1] - half[1] > 0.0
            && c[1] + half[1] < ht)
        {
            return Err(chk.bad(
                &key("center"),
                format!("{:?}", b.center),
                &format!("the body must lie inside the tank [0, {w}]×[0, {ht}]"),
            ));
        }
        let motion = match &b.motion {
            MotionSection::Fixed => Motion::Fixed,
            MotionSection::Constant { velocity } => {
                if !velocity.iter().all(|v| v.is_finite()) {
                    return Err(chk.bad(
                        &key("motion.velocity"),
                        format!("{velocity:?}"),
                        "must be two finite numbers [m/s]",
                    ));
                }
                Motion::Constant(Vec2::new(velocity[0], velocity[1]))
            }
            MotionSection::Spheric6 { direction } => {
                let d = Vec2::new(direction[0], direction[1]);
                if !(d.norm() > 0.0 && d.norm().is_finite()) {
                    return Err(chk.bad(
                        &key("motion.direction"),
                        format!("{direction:?}"),
                        "must be a non-zero vector",
                    ));
                }
                Motion::Spheric6 { dir: d / d.norm(), u: velocity }
            }
            MotionSection::Table { file } => {
                let p = case_path.parent().unwrap_or(Path::new(".")).join(file);
                let t = VelocityTable::read(&p).map_err(|e| chk.bad(&key("motion.file"), file.clone(), &e))?;
                Motion::Table(t)
            }
        };
        let l_ref = b.reference_length.unwrap_or(b.size[1]);
        if !(l_ref.is_finite() && l_ref > 0.0) {
            return Err(chk.bad(&key("reference_length"), l_ref.to_string(), "must be a finite number > 0 [m]"));
        }
        bodies.push(BodySpec { name: b.name.clone(), center: c, half, motion, l_ref });
    }
    let tank = Tank { size: Vec2::new(w, ht), fill_height: fill, walled, layers: layers as usize, velocity, bodies };
    let n = tank.count(dx);
    particle_cap(n, dx, chk)?;
    Ok(tank)
}

/// Refuses a resolution that gives more than [`MAX_PARTICLES`] particles.
pub(super) fn particle_cap(n: f64, dx: f64, chk: &Checker) -> Result<()> {
    if n > MAX_PARTICLES {
        return Err(chk.bad(
            "resolution.dx",
            dx.to_string(),
            &format!("gives {n:.3e} particles; at most {MAX_PARTICLES:.0e} are allowed"),
        ));
    }
    Ok(())
}

/// Validates the jet section (method.md §11.3): lengths multiples of Δ, the defaults in units of
/// H, the outflow inside the plate (beyond its end fluid would fall past the walls).
pub(super) fn validate_jet(js: &JetSetup, dx: f64, h: f64, chk: &Checker) -> Result<Jet> {
    let lattice = |key: &str, v: f64| -> Result<f64> {
        let k = v / dx;
        if !(v.is_finite() && v > 0.0) {
            return Err(chk.bad(key, v.to_string(), "must be a finite number > 0 [m]"));
        }
        if (k - k.round()).abs() > 1e-9 * k.max(1.0) {
            return Err(chk.bad(
                key,
                v.to_string(),
                &format!("must be a whole multiple of resolution.dx = {dx} (ratio {k})"),
            ));
        }
        Ok(v)
    };
    let hw = lattice("setup.half_width", js.half_width)?;
    let u = js.velocity;
    if !(u.is_finite() && u > 0.0) {
        return Err(chk.bad("setup.velocity", u.to_string(), "must be a finite number > 0 [m/s]"));
    }
    let inlet_height = lattice("setup.inlet_height", js.inlet_height.unwrap_or(5.0 * hw))?;
    if inlet_height < 2.0 * h {
        return Err(chk.bad(
            "setup.inlet_height",
            inlet_height.to_string(),
            &format!("must be at least 2h = {}", 2.0 * h),
        ));
    }
    let plate = lattice("setup.plate_half_length", js.plate_half_length.unwrap_or(10.0 * hw))?;
    if plate < hw {
        return Err(chk.bad(
            "setup.plate_half_length",
            plate.to_string(),
            &format!("must be at least setup.half_width = {hw}"),
        ));
    }
    let x_out = js.outflow_x.unwrap_or(plate);
    if !(x_out > hw && x_out <= plate) {
        return Err(chk.bad(
            "setup.outflow_x",
            x_out.to_string(),
            &format!("must lie in (setup.half_width, setup.plate_half_length] = ({hw}, {plate}] [m]"),
        ));
    }
    let min_layers = (2.0 * h / dx - 1e-9).ceil() as u64;
    let layers = js.wall_layers.unwrap_or(min_layers);
    if layers < min_layers || layers > 20 {
        return Err(chk.bad(
            "setup.wall_layers",
            layers.to_string(),
            &format!("must lie in [⌈2h/dx⌉ = {min_layers}, 20]"),
        ));
    }
    let buffer = js.buffer_layers.unwrap_or(min_layers + 1);
    if buffer < min_layers + 1 || buffer > 20 {
        return Err(chk.bad(
            "setup.buffer_layers",
            buffer.to_string(),
            &format!(
                "must lie in [⌈2h/dx⌉ + 1 = {}, 20] (the buffer must cover the support of the fluid below it)",
                min_layers + 1
            ),
        ));
    }
    let l_ref = js.reference_length.unwrap_or(5.0 * hw);
    if !(l_ref.is_finite() && l_ref > 0.0) {
        return Err(chk.bad("setup.reference_length", l_ref.to_string(), "must be a finite number > 0 [m]"));
    }
    let [w0, w1] = js.average_window;
    if !(w0.is_finite() && w1.is_finite() && 0.0 <= w0 && w0 < w1) {
        return Err(chk.bad(
            "setup.average_window",
            format!("{:?}", js.average_window),
            "must be [t0, t1] in tU/L with 0 ≤ t0 < t1",
        ));
    }
    let jet = Jet {
        half_width: hw,
        velocity: u,
        inlet_height,
        plate_half_length: plate,
        outflow_x: x_out,
        wall_layers: layers as usize,
        buffer_layers: buffer as usize,
        l_ref,
        window: [w0, w1],
    };
    let n = jet.count(dx);
    particle_cap(n, dx, chk)?;
    Ok(jet)
}
