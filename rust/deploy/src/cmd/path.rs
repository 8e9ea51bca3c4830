//! `quadgain path ...`: list the shipped EuRoC sequences, summarise a path.
// Doc comments here double as `--help` text, where backticks would show literally.
#![allow(clippy::doc_markdown)]
use std::io::Write;

use clap::{Args, Subcommand, ValueEnum};
use quadgain_sim::path::{
    builtin_name, builtin_sequences, PathInfo, PathOptions, PathSpec, TrajectoryFormat,
};
use serde::Serialize;

use crate::error::CliError;

/// `quadgain path` subcommands.
#[derive(Debug, Subcommand)]
pub enum PathCommand {
    /// Print the names of the shipped EuRoC sequences, one per line.
    List,
    /// Summarise a reference path AS IT WILL BE FLOWN: after trimming the rest / hand-carried
    /// segments, Gaussian smoothing, spline resampling and time scaling.
    ///
    /// Prints duration_s, path_length_m, samples (spline knots), bbox (min/max x, y, z, m) and
    /// max_speed_mps, as a table or, with --json, as one JSON object.
    Info(InfoArgs),
}

/// Arguments of `quadgain path info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// a shipped EuRoC sequence (see `quadgain path list`), e.g. V1_02_medium
    #[arg(required_unless_present = "file", conflicts_with = "file")]
    name: Option<String>,
    /// a trajectory file (quadgain CSV, EuRoC ASL data.csv or TUM) instead of a shipped sequence
    #[arg(long, value_name = "PATH")]
    file: Option<String>,
    /// layout of --file; detected from its header when absent
    #[arg(long, value_enum, requires = "file")]
    format: Option<FormatArg>,
    /// playback speed factor: 2 flies the path twice as fast (duration halves)
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    time_scale: f64,
    /// smoothing time constant, s: half-width of the equivalent ±S moving average (a Gaussian
    /// with sigma = S/sqrt(3)); 0 disables smoothing
    #[arg(long, default_value_t = PathOptions::default().smoothing_s, value_name = "S")]
    smoothing: f64,
    /// keep the resting / hand-carried segments at the start and end
    #[arg(long)]
    no_trim: bool,
    /// print one JSON object instead of a table
    #[arg(long)]
    json: bool,
}

/// Trajectory file layouts on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum FormatArg {
    /// `t_s,x,y,z,qw,qx,qy,qz`
    QuadgainCsv,
    /// EuRoC `state_groundtruth_estimate0/data.csv`
    EurocAsl,
    /// `timestamp tx ty tz qx qy qz qw`
    Tum,
}

impl From<FormatArg> for TrajectoryFormat {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::QuadgainCsv => Self::QuadgainCsv,
            FormatArg::EurocAsl => Self::EurocAsl,
            FormatArg::Tum => Self::Tum,
        }
    }
}

/// The JSON output of `path info`.
#[derive(Debug, Serialize)]
struct InfoReport<'a> {
    /// what was summarised (sequence name or file)
    source: &'a str,
    /// options it was built with
    options: &'a PathOptions,
    #[serde(flatten)]
    info: PathInfo,
}

/// Runs a `quadgain path` subcommand.
///
/// ## Errors
/// [`CliError::Path`] when the path cannot be loaded or built, [`CliError::Output`] when
/// stdout cannot be written.
pub fn run(command: &PathCommand) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    match command {
        PathCommand::List => {
            for name in builtin_sequences() {
                writeln!(out, "{name}")?;
            }
        }
        PathCommand::Info(args) => info(args, &mut out)?,
    }
    Ok(())
}

fn info(args: &InfoArgs, out: &mut impl Write) -> Result<(), CliError> {
    let opts = PathOptions {
        time_scale: args.time_scale,
        trim: !args.no_trim,
        smoothing_s: args.smoothing,
        ..PathOptions::default()
    };
    let (spec, source) = match (&args.file, &args.name) {
        (Some(file), _) => (
            PathSpec::File {
                path: file.clone(),
                format: args.format.map(Into::into),
            },
            file.clone(),
        ),
        (None, Some(name)) => {
            let canonical = builtin_name(name).map_or_else(|| name.clone(), str::to_owned);
            (
                PathSpec::Euroc {
                    sequence: canonical.clone(),
                },
                canonical,
            )
        }
        (None, None) => unreachable_args(),
    };
    let info = spec.build(&opts)?.info();
    if args.json {
        serde_json::to_writer(
            &mut *out,
            &InfoReport {
                source: &source,
                options: &opts,
                info,
            },
        )?;
        writeln!(out)?;
    } else {
        let trim = if opts.trim { "trimmed" } else { "untrimmed" };
        writeln!(
            out,
            "path {source} as flown ({trim}, smoothing {} s, time scale {})",
            opts.smoothing_s, opts.time_scale
        )?;
        writeln!(out, "  {:<15} {:>10.3}", "duration_s", info.duration_s)?;
        writeln!(
            out,
            "  {:<15} {:>10.3}",
            "path_length_m", info.path_length_m
        )?;
        writeln!(out, "  {:<15} {:>10}", "samples", info.samples)?;
        writeln!(out, "  {:<15} {:>10} {:>10} {:>10}", "bbox", "x", "y", "z")?;
        let [a, b, c] = info.bbox_min;
        writeln!(out, "  {:<15} {a:>10.3} {b:>10.3} {c:>10.3}", "  min_m")?;
        let [a, b, c] = info.bbox_max;
        writeln!(out, "  {:<15} {a:>10.3} {b:>10.3} {c:>10.3}", "  max_m")?;
        writeln!(
            out,
            "  {:<15} {:>10.3}",
            "max_speed_mps", info.max_speed_mps
        )?;
    }
    Ok(())
}

/// clap guarantees a name or `--file` (`required_unless_present`); reaching here is a bug in
/// the argument definitions, reported as clap's own usage error (exit status 2).
fn unreachable_args() -> ! {
    use clap::CommandFactory;
    crate::Cli::command()
        .error(
            clap::error::ErrorKind::MissingRequiredArgument,
            "give a sequence name or --file PATH",
        )
        .exit()
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::{info, PathCommand};
    use crate::{Cli, Command};

    fn info_output(argv: &[&str]) -> Result<String, crate::error::CliError> {
        let cli = Cli::try_parse_from(argv).expect("arguments parse");
        let Command::Path(PathCommand::Info(args)) = cli.command else {
            panic!("parsed as path info: {argv:?}")
        };
        let mut out = Vec::new();
        info(&args, &mut out)?;
        Ok(String::from_utf8(out).expect("UTF-8 output"))
    }

    #[test]
    fn json_output_is_one_object_with_the_info_fields() {
        let text = info_output(&[
            "quadgain",
            "path",
            "info",
            "V1_02_medium",
            "--json",
            "--time-scale",
            "2",
        ])
        .expect("runs");
        assert_eq!(text.lines().count(), 1, "one line of JSON");
        let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
        for key in [
            "duration_s",
            "path_length_m",
            "samples",
            "bbox_min",
            "bbox_max",
            "max_speed_mps",
        ] {
            assert!(v.get(key).is_some(), "JSON has `{key}`: {text}");
        }
        let d = v["duration_s"].as_f64().expect("duration number");
        assert!((d - 40.29).abs() < 0.05, "time-scaled duration {d} s");
        assert_eq!(v["source"], "V1_02_medium", "source named");
    }

    #[test]
    fn table_output_lists_every_quantity() {
        let text = info_output(&["quadgain", "path", "info", "v1_02_medium"]).expect("runs");
        for key in [
            "as flown",
            "duration_s",
            "path_length_m",
            "samples",
            "min_m",
            "max_m",
            "max_speed_mps",
        ] {
            assert!(text.contains(key), "table has `{key}`:\n{text}");
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let e = info_output(&["quadgain", "path", "info", "V9_99"]).expect_err("unknown sequence");
        assert!(
            e.to_string().contains("unknown EuRoC sequence `V9_99`"),
            "message: {e}"
        );
        let e = info_output(&["quadgain", "path", "info", "--file", "/nonexistent/x.csv"])
            .expect_err("missing file");
        assert!(
            e.to_string().starts_with("/nonexistent/x.csv: cannot read"),
            "message: {e}"
        );
        assert!(
            Cli::try_parse_from(["quadgain", "path", "info"]).is_err(),
            "a name or --file is required"
        );
        assert!(
            Cli::try_parse_from([
                "quadgain",
                "path",
                "info",
                "V1_02_medium",
                "--file",
                "a.csv"
            ])
            .is_err(),
            "name and --file conflict"
        );
    }
}
