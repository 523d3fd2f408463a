//! The bridge's worker processes, found in `/proc` (shared by the bridge tests of `efs-env`
//! and `efs-codegen`, which include this file).
#![allow(dead_code)] // each including test reads the fields it needs

/// A worker process: its pid, its parent's and its process group.
pub struct Worker {
    pub pid: u32,
    pub ppid: u32,
    pub pgrp: u32,
}

/// Every live process whose command line is the bridge's worker bootstrap.
pub fn workers() -> Vec<Worker> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let cmd = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        if !String::from_utf8_lossy(&cmd).contains("efs-codegen Gymnasium worker") {
            continue;
        }
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
        // After the parenthesised name: state, ppid, pgrp.
        let field = |k: usize| {
            stat.rsplit_once(')')
                .and_then(|(_, rest)| rest.split_whitespace().nth(k))
                .and_then(|p| p.parse::<u32>().ok())
        };
        if let (Some(ppid), Some(pgrp)) = (field(1), field(2)) {
            out.push(Worker { pid, ppid, pgrp });
        }
    }
    out
}
