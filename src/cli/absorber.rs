//! `crater absorber`: how much of a longitudinal pulse the absorbing layer reflects.

use super::common::usage;

/// Arguments of `crater absorber`.
#[derive(clap::Args)]
pub struct Args {
    /// Layer thicknesses, a.
    #[arg(long, value_delimiter = ',', default_value = "4")]
    pub thickness: Vec<f64>,
    /// Damping rates at the plate's face, per bond period T0.
    #[arg(long, value_delimiter = ',', default_value = "7")]
    pub rates: Vec<f64>,
    /// Pulse half widths sigma, a (Gaussian strain profile).
    #[arg(long, value_delimiter = ',', default_value = "1.5,3,6,12")]
    pub sigma: Vec<f64>,
    /// Peak strain of the pulse.
    #[arg(long, default_value_t = 0.01)]
    pub strain: f64,
    /// Powers of the layer's damping profile (rate s^power).
    #[arg(long, value_delimiter = ',', default_value = "5")]
    pub power: Vec<f64>,
    /// Length of the undamped plate above the layer, a.
    #[arg(long, default_value_t = 96.0)]
    pub interior: f64,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    cmd_absorber(&a.thickness, &a.rates, &a.sigma, a.strain, &a.power, a.interior)
}

fn cmd_absorber(
    thickness: &[f64],
    rates: &[f64],
    sigma: &[f64],
    strain: f64,
    power: &[f64],
    interior: f64,
) -> anyhow::Result<()> {
    let check = |name: &str, v: &[f64], lo: f64, hi: f64| -> anyhow::Result<()> {
        match v.iter().find(|x| !(x.is_finite() && **x > lo && **x <= hi)) {
            Some(x) => Err(usage(name, format!("{x} is out of range: allowed ({lo}, {hi}]"))),
            None if v.is_empty() => Err(usage(name, "no values given".into())),
            None => Ok(()),
        }
    };
    check("thickness", thickness, 0.0, 200.0)?;
    check("rates", rates, 0.0, 50.0)?;
    check("sigma", sigma, 0.0, 12.0)?;
    check("strain", &[strain], 0.0, 0.05)?;
    check("power", power, 0.0, 6.0)?;
    check("interior", &[interior], 12.0, 400.0)?;
    println!("| layer thickness, a | rate, 1/T0 | profile power | pulse sigma, a | reflected energy |");
    println!("|---:|---:|---:|---:|---:|");
    for &t in thickness {
        for &r in rates {
            for &pw in power {
                for &sg in sigma {
                    let spec = crater::absorber::PulseSpec {
                        thickness: t,
                        rate_per_t0: r,
                        power: pw,
                        sigma: sg,
                        strain,
                        interior,
                        ..Default::default()
                    };
                    let res = crater::absorber::reflection(&spec);
                    println!("| {t} | {r} | {pw} | {sg} | {:.2}% |", 100.0 * res.reflected);
                }
            }
        }
    }
    Ok(())
}
