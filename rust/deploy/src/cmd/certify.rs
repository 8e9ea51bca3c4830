//! `quadgain certify`: the gain certificate of every controller's tuned gains (docs/CONTROL.md):
//! margins over the +-25 % effectiveness family at `alpha = 0`, at the worst vertex of the
//! certified box and at the worst vertex of the paper's box, and the certified box itself.
use std::io::Write;

use clap::Args;
use quadgain_control::certificate::Margins;
use quadgain_control::pid::CHANNEL_NAMES;
use quadgain_control::config_for;

use super::common;
use crate::error::CliError;

/// Print the gain certificate of the controllers' fixed gains as Markdown (or JSON).
#[derive(Debug, Args)]
pub struct CertifyArgs {
    /// controllers (comma list or `all`)
    #[arg(long, default_value = "all")]
    pub controllers: String,
    /// print the certificates as JSON instead of tables
    #[arg(long)]
    pub json: bool,
}

fn cell(m: &Margins) -> String {
    if !m.stable {
        return format!("unstable (c = {:.2})", m.effectiveness);
    }
    format!("{:.1} deg / {:.1} dB (c = {:.2})", m.phase_margin_deg, m.gain_margin_db(), m.effectiveness)
}

/// Run the subcommand.
///
/// # Errors
/// An unknown controller or gains the certificate refuses.
pub fn run(args: &CertifyArgs) -> Result<(), CliError> {
    let kinds = common::controllers(&args.controllers)?;
    let mut out = std::io::stdout().lock();
    let mut all = serde_json::Map::new();
    for kind in kinds {
        let config = config_for(kind);
        let Some(cert) = config.gain_certificate(kind)? else {
            if !args.json {
                writeln!(out, "## {kind}\n\nno PID (nothing to certify): `{kind}` computes its thrust and moments itself at the inner rate\n")?;
            }
            continue;
        };
        if args.json {
            all.insert(kind.name().to_string(), serde_json::to_value(&*cert)?);
            continue;
        }
        let c = &cert.config;
        let (lo, hi) = c.effectiveness_range();
        writeln!(
            out,
            "## {kind}\n\nrequired: {} deg phase, {} dB gain margin for c in [{lo:.3}, {hi:.3}] (+-{} % on mass, inertia, k_f, k_m)\n",
            c.phase_margin_deg, c.gain_margin_db, c.parameter_range * 100.0
        )?;
        writeln!(out, "| channel | Kp0 / Ki0 / Kd0 | alpha = 0 | worst certified vertex | paper box's worst vertex | certified alpha box (Kp; Ki; Kd) |")?;
        writeln!(out, "|---|---|---|---|---|---|")?;
        for (i, ch) in cert.channels.iter().enumerate() {
            let g = config.pid.base;
            let b = ch.alpha_bounds;
            writeln!(
                out,
                "| {} | {:.1} / {:.1} / {:.2} | {} | {} | {} | [{:.2}, {:.2}]; [{:.2}, {:.2}]; [{:.2}, {:.2}] |",
                CHANNEL_NAMES[i],
                g.kp[i],
                g.ki[i],
                g.kd[i],
                cell(&ch.base),
                cell(&ch.worst_vertex),
                cell(&ch.paper_box_worst),
                b[0][0],
                b[0][1],
                b[1][0],
                b[1][1],
                b[2][0],
                b[2][1]
            )?;
        }
        writeln!(out)?;
    }
    if args.json {
        serde_json::to_writer_pretty(&mut out, &all)?;
        writeln!(out)?;
    }
    Ok(())
}
