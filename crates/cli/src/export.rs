//! `armcal export`: a result JSON for other tools, converted by `armcal-export`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use armcal_export::Format;

/// `armcal export RESULT.json --format urdf|yaml|json [--out FILE]`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The result JSON: what `armcal run --json`, `armcal calibrate --json` or `armcal handeye
    /// --json` wrote.
    result: PathBuf,
    /// urdf (fixed joints, and the corrected joints of a calibrated URDF robot), yaml (ROS hand-eye layout) or json (normalized).
    #[arg(long, value_enum)]
    format: FormatArg,
    /// Write to this file instead of standard output.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

/// The formats, as clap sees them (the library does not depend on clap).
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum FormatArg {
    Urdf,
    Yaml,
    Json,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Urdf => Format::Urdf,
            FormatArg::Yaml => Format::Yaml,
            FormatArg::Json => Format::Json,
        }
    }
}

pub fn export(args: &ExportArgs) -> Result<()> {
    let result = armcal_export::read(&args.result)?;
    let format = Format::from(args.format);
    let text = armcal_export::render(&result, format)?;
    // On stderr, so that the converted document on stdout stays clean.
    for note in &result.notes {
        eprintln!("note: not exported: {note}");
    }
    match &args.out {
        Some(path) => {
            std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
            outln!(
                "wrote {} ({} transforms, {format}, metres and radians)",
                path.display(),
                result.transforms.len()
            );
        }
        None => out!("{text}"),
    }
    Ok(())
}
