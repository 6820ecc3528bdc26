//! `soccer iox2-config [--prefix P]`: prints iceoryx2's config file for the stack with
//! prefix `P`, so that iceoryx2's own tools (`iox2 service list`, `iox2 node list`,
//! `iox2 service hz …`) and plain iceoryx2 programs (the Python examples) see that stack.
//!
//! The file is [`runtime::ipc::stack_config`], the config every process of the stack creates
//! its node with, serialised by [`runtime::ipc::stack_config_toml`]. The repository ships the
//! one for the default prefix as `config/iceoryx2.toml`, where iceoryx2 looks first (relative
//! to the working directory); `services/soccer/tests/iox2_config.rs` checks that it is this
//! command's output.

use std::io::Write as _;
use std::path::PathBuf;

/// Arguments of `soccer iox2-config`.
#[derive(Debug, Clone)]
pub struct Iox2ConfigArgs {
    /// The stack config (for the prefix when `prefix` is not given).
    pub config: PathBuf,
    /// The stack prefix.
    pub prefix: Option<String>,
}

/// The exit code for a prefix that is not one.
const EXIT_BAD_PREFIX: i32 = 2;

/// Runs `soccer iox2-config`: the file on stdout, exit 0; a bad prefix or config is one line
/// on stderr, exit 2.
pub fn iox2_config_command(args: Iox2ConfigArgs) -> i32 {
    // With --prefix the stack config is not needed (nor read): the file depends on the
    // prefix alone.
    let prefix = match args.prefix {
        Some(p) => p,
        None => match crate::load_config(&args.config, None) {
            Ok(c) => c.stack.prefix,
            Err(code) => return code,
        },
    };
    match runtime::ipc::stack_config_toml(&prefix) {
        Ok(text) => {
            let mut out = std::io::stdout().lock();
            match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
                Ok(()) => 0,
                Err(e) => {
                    log::error!("writing the config: {e}");
                    1
                }
            }
        }
        Err(e) => {
            log::error!("{e}");
            EXIT_BAD_PREFIX
        }
    }
}
