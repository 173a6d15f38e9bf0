//! The absorbing layer's reflection, measured with the pulse test of `crater::absorber` (a
//! longitudinal plane pulse in the lattice's chain of (002) planes, CPU f64): the scene's
//! default layer sends back less than 5% of a pulse as long as the quick scene's ball is
//! wide, a free face sends it all back, and the chain conserves energy without a layer.

use crater::absorber::{reflection, stress_free_spacing, PulseSpec};
use crater::scene::EffectParams;

/// The quick scene's ball diameter in lattice spacings (300 requested particles).
const QUICK_D_A: f64 = 7.25;

fn default_layer(sigma: f64) -> PulseSpec {
    let p = EffectParams::default();
    PulseSpec {
        thickness: p.absorbing_thickness.in_a(QUICK_D_A),
        rate_per_t0: p.absorbing_max_rate,
        power: p.absorbing_power,
        sigma,
        interior: 96.0,
        ..Default::default()
    }
}

#[test]
fn the_default_layer_reflects_under_five_percent_of_a_ball_sized_pulse() {
    // sigma = 3 a: a Gaussian strain pulse whose full width (about 2.4 sigma at half height)
    // is the ball's radius, the length of the compression an impact at about twice the model's
    // sound speed sends in (c_l d / v).
    let r = reflection(&default_layer(3.0));
    eprintln!(
        "default layer ({:.2} a, {} per T0, power {}): {:.2}% reflected",
        r.spec.thickness,
        r.spec.rate_per_t0,
        r.spec.power,
        100.0 * r.reflected
    );
    assert!(r.reflected < 0.05, "the default layer reflects {:.2}% of the pulse", 100.0 * r.reflected);
    assert!(r.reflected > -0.01, "a negative reflection means the measurement is broken: {}", r.reflected);
}

#[test]
fn a_free_face_sends_the_pulse_back_and_a_thin_stiff_layer_reflects_much_of_it() {
    // A layer so weak it does nothing: the free bottom face reflects the whole pulse.
    let free = reflection(&PulseSpec { rate_per_t0: 1e-6, ..default_layer(3.0) });
    assert!(free.reflected > 0.9, "a free face reflected only {:.1}%", 100.0 * free.reflected);
    // A thin layer with a steep, strong drag acts almost like a wall.
    let stiff = reflection(&PulseSpec { thickness: 2.0, rate_per_t0: 40.0, power: 1.0, ..default_layer(3.0) });
    assert!(stiff.reflected > 0.3, "a 2 a layer at 40 per T0 reflected only {:.1}%", 100.0 * stiff.reflected);
}

#[test]
fn the_chain_conserves_energy_and_starts_free_of_stress() {
    let r = reflection(&PulseSpec { rate_per_t0: 1e-9, ..default_layer(3.0) });
    // Before the pulse reaches the bottom, the interior keeps all of it.
    let early: Vec<f64> = r.curve.iter().filter(|(t, _)| *t < 2.0).map(|c| c.1).collect();
    let worst = early.iter().map(|e| (e - 1.0).abs()).fold(0.0, f64::max);
    assert!(worst < 2e-3, "the interior's energy changed by {worst} before the pulse reached the layer");
    // The plane spacing is within 1% of the cubic lattice's and free of normal stress.
    let h = stress_free_spacing(0.98, 2.1);
    assert!((h / (0.98 / 2f64.sqrt()) - 1.0).abs() < 0.01, "spacing {h}");
}
