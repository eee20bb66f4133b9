//! `orchestrator model`: prints a model file of `models/` (Tiger, the text
//! written by hand) or generates one (RockSample(n, k), Tag, the maze), in
//! Cassandra's `.pomdp` format, or RockSample's remote sensors as a sources
//! file (TOML, `docs/sources.md`), to stdout or `--out FILE`.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use shared::models::{TIGER_POMDP, maze::Maze, rocksample::RockSample, tag::Tag};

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
    /// Remote rock sensors for RockSample(N, K): a sources file (TOML,
    /// docs/sources.md) of fixed sensors at the corners and a patrol.
    RocksampleSensors {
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
        Which::RocksampleSensors { n, k } => RockSample::new(*n, *k)
            .map_err(anyhow::Error::msg)
            .context("invalid RockSample size")?
            .default_sensors_toml()
            .map_err(anyhow::Error::msg)
            .context("cannot place RockSample sensors")?,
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
        assert_eq!(cmdline::exit::code_number(&err), 2);
    }

    #[test]
    fn prints_rocksample_sensors_and_refuses_a_model_without_rocks() {
        let dir = std::env::temp_dir().join(format!("orchestrator-sensors-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("rs.toml");
        let args = ModelArgs {
            which: Which::RocksampleSensors { n: 3, k: 2 },
            out: Some(out.clone()),
        };
        assert_eq!(run(&args).unwrap(), ExitCode::SUCCESS);
        let written = std::fs::read_to_string(&out).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let rs = RockSample::new(3, 2).unwrap();
        assert_eq!(written, rs.default_sensors_toml().unwrap());
        let model = shared::pomdp_file::parse(&rs.to_pomdp_text()).unwrap();
        assert_eq!(
            shared::sources_file::parse(&written, &model)
                .unwrap()
                .sources
                .len(),
            5
        );
        let none = ModelArgs {
            which: Which::RocksampleSensors { n: 3, k: 0 },
            out: None,
        };
        assert_eq!(
            format!("{:#}", run(&none).unwrap_err()),
            "cannot place RockSample sensors: RockSample with no rocks has nothing to sense"
        );
    }
}
