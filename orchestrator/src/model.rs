//! `orchestrator model`: prints a model file of `models/` (Tiger, the text
//! written by hand) or generates one (RockSample(n, k), Tag, the maze), in
//! Cassandra's `.pomdp` format, to stdout or `--out FILE`.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use shared::problems::{TIGER_POMDP, maze::Maze, rocksample::RockSample, tag::Tag};

/// `orchestrator model`.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Which model.
    #[command(subcommand)]
    pub which: Which,
    /// Write the file here instead of stdout.
    #[arg(long, value_name = "FILE", global = true)]
    pub out: Option<PathBuf>,
}

/// The models.
#[derive(Debug, Subcommand)]
pub enum Which {
    /// Tiger (Kaelbling, Littman and Cassandra 1998): models/tiger.pomdp.
    Tiger,
    /// RockSample(N, K) (Smith and Simmons 2004): an N x N grid, K rocks.
    Rocksample {
        /// The side of the grid.
        n: usize,
        /// The number of rocks.
        k: usize,
    },
    /// Tag (Pineau, Gordon and Thrun 2003): 870 states.
    Tag,
    /// A small Hallway-like maze (31 states, the goal absorbing).
    Maze,
}

/// `orchestrator model`.
pub fn run(args: &ModelArgs) -> anyhow::Result<ExitCode> {
    let text = match &args.which {
        Which::Tiger => TIGER_POMDP.to_owned(),
        Which::Rocksample { n, k } => RockSample::new(*n, *k)
            .map_err(anyhow::Error::msg)
            .context("invalid RockSample size")?
            .to_pomdp_text(),
        Which::Tag => Tag.to_pomdp_text(),
        Which::Maze => Maze::new().to_pomdp_text(),
    };
    match &args.out {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?
        }
        None => std::io::stdout()
            .lock()
            .write_all(text.as_bytes())
            .context("writing the model to stdout")?,
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_generated_text_and_refuses_bad_sizes() {
        let dir = std::env::temp_dir().join(format!("orchestrator-model-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("rs.pomdp");
        let args = ModelArgs {
            which: Which::Rocksample { n: 3, k: 2 },
            out: Some(out.clone()),
        };
        assert_eq!(run(&args).unwrap(), ExitCode::SUCCESS);
        let written = std::fs::read_to_string(&out).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(written, RockSample::new(3, 2).unwrap().to_pomdp_text());
        let bad = ModelArgs {
            which: Which::Rocksample { n: 2, k: 4 },
            out: None,
        };
        let err = run(&bad).unwrap_err();
        assert_eq!(
            format!("{err:#}"),
            "invalid RockSample size: k = 4 rocks: at most 16, and fewer than the 4 cells"
        );
        assert_eq!(shared::exit::code_number(&err), 2);
    }
}
