//! The command line, one file per group of commands (main.rs parses and dispatches).

pub mod model;
