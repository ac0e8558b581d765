//! Where a recording goes: a `.rrd` file next to the other outputs, a running viewer
//! (`--connect [URL]`), or a viewer spawned for it (`--spawn`). A viewer that cannot be reached
//! is a warning, never a failure: the file is still written.

use crate::error::RecordError;
use rerun::RecordingStream;
use rerun::sink::{FileSink, GrpcSink, LogSink};
use std::path::Path;
use std::time::Duration;

/// The default address of a Rerun viewer's gRPC proxy.
pub const DEFAULT_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// How to install the viewer that matches this SDK.
pub const INSTALL_HINT: &str = "install the Rerun viewer 0.36 with `pip install rerun-sdk==0.36.3` \
     or `cargo install rerun-cli --version 0.36.3 --locked`";

/// A live viewer to send the recording to, besides the file.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Viewer {
    /// None: the file only.
    #[default]
    None,
    /// A running viewer at this URL (`rerun+http://host:port/proxy`).
    Connect(String),
    /// Start the `rerun` viewer and stream to it.
    Spawn,
}

/// An open recording.
pub struct Recorder {
    /// The stream (public so callers can log archetypes of their own).
    pub rec: RecordingStream,
    /// What went wrong with the viewer, for the caller to print.
    pub warnings: Vec<String>,
}

/// `host:port` of a `rerun+http://host:port/...` URL.
fn socket_of(url: &str) -> Option<String> {
    let rest = url.split_once("://")?.1;
    let hostport = rest.split('/').next()?;
    hostport.contains(':').then(|| hostport.to_string())
}

/// Whether something accepts connections at the URL's address (within half a second).
fn reachable(url: &str) -> Result<(), String> {
    use std::net::ToSocketAddrs;
    let addr = socket_of(url)
        .ok_or_else(|| format!("`{url}` is not of the form rerun+http://host:port/proxy"))?;
    let addrs: Vec<_> = addr
        .to_socket_addrs()
        .map_err(|e| format!("cannot resolve {addr}: {e}"))?
        .collect();
    for a in &addrs {
        if std::net::TcpStream::connect_timeout(a, Duration::from_millis(500)).is_ok() {
            return Ok(());
        }
    }
    Err(format!("nothing listens at {addr}"))
}

/// Whether an executable is on the PATH.
fn on_path(name: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|paths| std::env::split_paths(&paths).any(|d| d.join(name).is_file()))
}

impl Recorder {
    /// Open a recording named `name` to `file` (None: no file) and `viewer`. Returns None when
    /// there is nowhere to send it (no file, and no viewer reachable).
    pub fn open(
        name: &str,
        file: Option<&Path>,
        viewer: &Viewer,
    ) -> Result<Option<Recorder>, RecordError> {
        let mut sinks: Vec<Box<dyn LogSink>> = Vec::new();
        let mut warnings = Vec::new();
        if let Some(path) = file {
            let sink = FileSink::new(path).map_err(|e| RecordError::File {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
            sinks.push(Box::new(sink));
        }
        let url = match viewer {
            Viewer::None => None,
            Viewer::Connect(url) => Some(url.clone()),
            Viewer::Spawn => {
                if !on_path("rerun") {
                    warnings.push(format!(
                        "--spawn: no `rerun` viewer on the PATH; {INSTALL_HINT}{}",
                        file.map(|f| format!(", then open {}", f.display()))
                            .unwrap_or_default()
                    ));
                    None
                } else {
                    match rerun::spawn(&rerun::SpawnOptions::default()) {
                        Ok(_) => Some(DEFAULT_URL.to_string()),
                        Err(e) => {
                            warnings.push(format!("--spawn: the viewer did not start: {e}"));
                            None
                        }
                    }
                }
            }
        };
        if let Some(url) = url {
            match reachable(&url).and_then(|()| {
                match url.parse::<rerun::external::re_uri::RedapUri>() {
                    Ok(rerun::external::re_uri::RedapUri::Proxy(uri)) => Ok(uri),
                    Ok(_) => Err(format!(
                        "`{url}` is not a viewer's proxy address (.../proxy)"
                    )),
                    Err(e) => Err(format!("`{url}`: {e}")),
                }
            }) {
                Ok(uri) => sinks.push(Box::new(GrpcSink::new(uri))),
                Err(e) => warnings.push(format!(
                    "no Rerun viewer reached at {url} ({e}); {}",
                    match file {
                        Some(f) => format!("the recording is still written to {}", f.display()),
                        None => "nothing is recorded".to_string(),
                    }
                )),
            }
        }
        if sinks.is_empty() {
            return Ok(None);
        }
        let rec = rerun::RecordingStreamBuilder::new("cuffsim")
            .recording_name(name)
            .set_sinks(sinks)
            .map_err(|e| RecordError::Stream(e.to_string()))?;
        Ok(Some(Recorder { rec, warnings }))
    }

    /// Send the recording's layout, as its default and active blueprint (see
    /// [`crate::blueprint`] for why active).
    pub fn send_layout(&self, layout: &crate::blueprint::Layout) -> Result<(), RecordError> {
        crate::blueprint::send(&self.rec, layout)
    }

    /// Flush everything to the sinks (the file is complete when this returns).
    pub fn finish(self) -> Result<(), RecordError> {
        self.rec
            .flush_blocking()
            .map_err(|e| RecordError::Stream(e.to_string()))?;
        drop(self.rec);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_give_their_socket() {
        assert_eq!(socket_of(DEFAULT_URL).as_deref(), Some("127.0.0.1:9876"));
        assert_eq!(
            socket_of("rerun+http://viewer.lab:9000/proxy").as_deref(),
            Some("viewer.lab:9000")
        );
        assert_eq!(socket_of("nonsense"), None);
    }
}
