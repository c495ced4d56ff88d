//! `serve`: the render service under load. A `manylights serve` process (the binary beside
//! this one) with five users; first status requests alone at the target rate (the
//! baseline, measured in the same run), then the same requests while fifty clients at once
//! upload a scene and submit a render each and both cores render the queue. Reports the
//! latency percentiles of both phases, what became of every submission (done, or refused
//! with a JSON error) and the renders' throughput.

use crate::common::{emit, BenchArgs};
use anyhow::{bail, Context, Result};
use manylights_serve::client::{Client, Response};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier, Mutex};
use std::time::{Duration, Instant};

const USERS: usize = 5;
/// Jobs one user may have queued or rendering: lower than the submissions per user, so that
/// some are refused (429) and the refusals are checked too.
const MAX_QUEUED: usize = 8;
const POLLERS: usize = 10;

/// The server process; killed when dropped.
struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn manylights_exe() -> Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let p = exe
        .parent()
        .context("the benchmark's folder")?
        .join(format!("manylights{}", std::env::consts::EXE_SUFFIX));
    if !p.exists() {
        bail!(
            "{} is missing: build it first (cargo build --release --bin manylights)",
            p.display()
        );
    }
    Ok(p)
}

fn token(exe: &Path, data: &Path, name: &str) -> Result<String> {
    let out = Command::new(exe)
        .args(["serve", "token", "create", name, "--data"])
        .arg(data)
        .output()?;
    if !out.status.success() {
        bail!("token create: {}", String::from_utf8_lossy(&out.stderr));
    }
    Ok(String::from_utf8(out.stdout)?.trim().to_string())
}

fn start(exe: &Path, data: &Path) -> Result<(Server, String)> {
    let mut child = Command::new(exe)
        .args(["serve", "--listen", "127.0.0.1:0", "--data"])
        .arg(data)
        .args(["--threads", "0", "--concurrent", "1"])
        .args(["--max-queued", &MAX_QUEUED.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .context("starting manylights serve")?;
    let mut line = String::new();
    BufReader::new(child.stdout.take().context("the server's output")?).read_line(&mut line)?;
    let server = Server(child);
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .with_context(|| format!("no address in the server's first line {line:?}"))?
        .to_string();
    Ok((server, addr))
}

/// Latency percentiles of `v` (seconds) in milliseconds: p50, p90, p99, max.
fn percentiles(v: &mut [f64]) -> [f64; 4] {
    if v.is_empty() {
        return [f64::NAN; 4];
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] * 1e3;
    [at(0.5), at(0.9), at(0.99), v[v.len() - 1] * 1e3]
}

/// What a phase of status requests measured.
#[derive(Default)]
struct Polled {
    latencies: Vec<f64>,
    /// Requests that got no answer or a 5xx.
    errors: usize,
    seconds: f64,
}

/// Status requests from `POLLERS` threads at `rate` per second in all, each on its own
/// schedule (a late request goes at once, and its wait is not hidden), until `stop` or
/// `secs`. The mix: a job of the user's, the user's job list, the health check.
fn poll(
    clients: &[Client],
    jobs: &Mutex<Vec<(usize, String)>>,
    rate: f64,
    secs: f64,
    stop: &AtomicBool,
) -> Polled {
    let period = Duration::from_secs_f64(POLLERS as f64 / rate);
    let t0 = Instant::now();
    let per: Vec<Polled> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..POLLERS)
            .map(|p| {
                s.spawn(move || {
                    let mut out = Polled::default();
                    let mut next = t0 + period.mul_f64(p as f64 / POLLERS as f64);
                    let mut k = p;
                    while t0.elapsed().as_secs_f64() < secs && !stop.load(Ordering::Relaxed) {
                        let now = Instant::now();
                        if next > now {
                            std::thread::sleep(next - now);
                        }
                        next += period;
                        k += 1;
                        let (user, path) = match k % 3 {
                            0 => (k % USERS, "/api/health".to_string()),
                            1 => (k % USERS, "/api/jobs".to_string()),
                            _ => {
                                let jobs = jobs.lock().unwrap();
                                let (u, id) = &jobs[k % jobs.len()];
                                (*u, format!("/api/jobs/{id}"))
                            }
                        };
                        let t = Instant::now();
                        match clients[user].get(&path) {
                            Ok(r) if r.status < 500 => {
                                out.latencies.push(t.elapsed().as_secs_f64())
                            }
                            _ => out.errors += 1,
                        }
                    }
                    out
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut all = Polled {
        seconds: t0.elapsed().as_secs_f64(),
        ..Polled::default()
    };
    for p in per {
        all.latencies.extend(p.latencies);
        all.errors += p.errors;
    }
    all
}

/// One submission's outcome.
struct Submitted {
    upload_s: f64,
    submit_s: f64,
    /// The job's id where it was accepted.
    job: Option<(usize, String)>,
    /// Status and error of a refusal (or of a failed upload).
    refused: Option<(u16, String)>,
}

fn is_clean_refusal(r: &Response) -> bool {
    (400..500).contains(&r.status) && !r.error().is_empty()
}

fn upload_and_submit(
    client: &Client,
    user: usize,
    i: usize,
    cbox: &[u8],
    resolution: &str,
) -> Result<Submitted> {
    let t = Instant::now();
    let r = client.upload(&[("cbox.xml", cbox)], &[("name", &format!("load {i}"))])?;
    let upload_s = t.elapsed().as_secs_f64();
    if r.status != 200 && r.status != 201 {
        if !is_clean_refusal(&r) {
            bail!("upload {i}: status {} without a JSON error", r.status);
        }
        return Ok(Submitted {
            upload_s,
            submit_s: 0.0,
            job: None,
            refused: Some((r.status, r.error())),
        });
    }
    let scene = r.json()["id"]
        .as_str()
        .context("the upload's id")?
        .to_string();
    let body =
        serde_json::json!({ "scene": scene, "quality": "preview", "resolution": resolution });
    let t = Instant::now();
    let key = format!("load-{i}");
    let r = client.request(
        "POST",
        "/api/jobs",
        &[
            ("Content-Type", "application/json"),
            ("Idempotency-Key", &key),
        ],
        body.to_string().as_bytes(),
    )?;
    let submit_s = t.elapsed().as_secs_f64();
    if r.status == 200 || r.status == 201 || r.status == 202 {
        let id = r.json()["id"].as_str().context("the job's id")?.to_string();
        return Ok(Submitted {
            upload_s,
            submit_s,
            job: Some((user, id)),
            refused: None,
        });
    }
    if !is_clean_refusal(&r) {
        bail!("submission {i}: status {} without a JSON error", r.status);
    }
    Ok(Submitted {
        upload_s,
        submit_s,
        job: None,
        refused: Some((r.status, r.error())),
    })
}

fn row(report: &mut String, what: &str, n: usize, mut v: Vec<f64>, extra: &str) {
    let [p50, p90, p99, max] = percentiles(&mut v);
    let line = format!("| {what} | {n} | {p50:.1} | {p90:.1} | {p99:.1} | {max:.1} | {extra} |\n");
    emit(&line);
    report.push_str(&line);
}

pub fn bench_serve(args: &BenchArgs, root: &Path, report: &mut String) -> Result<()> {
    let exe = manylights_exe()?;
    let (clients_n, secs, rate, idle_secs, resolution) = if args.quick {
        (10, 10.0, 200.0, 3.0, "64x64")
    } else {
        (50, 60.0, 500.0, 10.0, "96x96")
    };
    let data = args.out.join("serve-load");
    let _ = std::fs::remove_dir_all(&data);
    std::fs::create_dir_all(&data)?;
    let tokens: Vec<String> = (0..USERS)
        .map(|u| token(&exe, &data, &format!("user{u}")))
        .collect::<Result<_>>()?;
    let (server, addr) = start(&exe, &data)?;
    let clients: Vec<Client> = tokens.iter().map(|t| Client::new(&addr, Some(t))).collect();
    let cbox = std::fs::read(root.join("scenes/cbox/cbox.xml"))?;

    // one render first, so that the pollers have a job of each user to ask about
    let mut warm = Vec::new();
    for (u, c) in clients.iter().enumerate() {
        let s = upload_and_submit(c, u, 1000 + u, &cbox, resolution)?;
        warm.push(s.job.context("the warm-up job was refused")?);
    }
    // the jobs' last views, once every one has ended
    let wait_done = |jobs: &[(usize, String)], limit: f64| -> Result<Vec<serde_json::Value>> {
        let t0 = Instant::now();
        loop {
            let views: Vec<serde_json::Value> = jobs
                .iter()
                .map(|(u, id)| Ok(clients[*u].get(&format!("/api/jobs/{id}"))?.json()))
                .collect::<Result<_>>()?;
            let states: Vec<&str> = views
                .iter()
                .map(|j| j["state"].as_str().unwrap_or("?"))
                .collect();
            if states
                .iter()
                .all(|s| ["done", "failed", "cancelled"].contains(s))
            {
                return Ok(views);
            }
            if t0.elapsed().as_secs_f64() > limit {
                bail!("jobs still unfinished after {limit} s: {states:?}");
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    };
    wait_done(&warm, 300.0)?;
    let jobs = Mutex::new(warm.clone());
    let stop = AtomicBool::new(false);

    emit(&format!(
        "serve: status requests alone at {rate} per second for {idle_secs} s, then with {clients_n} clients uploading and submitting at once for {secs} s\n"
    ));
    let mut idle = poll(&clients, &jobs, rate, idle_secs, &stop);

    // the load: every client at once, while the pollers go on
    let barrier = Arc::new(Barrier::new(clients_n));
    let load_ms = manylights_serve::store::now_ms();
    let (mut busy, submitted) = std::thread::scope(|s| -> Result<(Polled, Vec<Submitted>)> {
        let pollers = s.spawn(|| poll(&clients, &jobs, rate, secs, &stop));
        let submitters: Vec<_> = (0..clients_n)
            .map(|i| {
                let (barrier, clients, cbox, jobs) = (barrier.clone(), &clients, &cbox, &jobs);
                s.spawn(move || -> Result<Submitted> {
                    barrier.wait();
                    let user = i % USERS;
                    let r = upload_and_submit(&clients[user], user, i, cbox, resolution)?;
                    if let Some(j) = &r.job {
                        jobs.lock().unwrap().push(j.clone());
                    }
                    Ok(r)
                })
            })
            .collect();
        let submitted = submitters
            .into_iter()
            .map(|h| h.join().unwrap())
            .collect::<Result<Vec<_>>>();
        if submitted.is_err() {
            stop.store(true, Ordering::Relaxed);
        }
        let busy = pollers.join().unwrap();
        Ok((busy, submitted?))
    })?;
    let accepted: Vec<(usize, String)> = submitted.iter().filter_map(|s| s.job.clone()).collect();
    let views = wait_done(&accepted, 900.0)?;
    let last_ms = views
        .iter()
        .filter_map(|j| j["finished"].as_i64())
        .max()
        .unwrap_or(load_ms);
    let all_ended = (last_ms - load_ms) as f64 / 1e3;
    let render_s: Vec<f64> = views
        .iter()
        .filter_map(|j| j["result"]["seconds"].as_f64())
        .collect();
    let mean_render = render_s.iter().sum::<f64>() / render_s.len().max(1) as f64;
    drop(server);
    let _ = std::fs::remove_dir_all(&data);

    let done = views.iter().filter(|j| j["state"] == "done").count();
    let refused: Vec<&(u16, String)> = submitted
        .iter()
        .filter_map(|s| s.refused.as_ref())
        .collect();
    let mut refusals: Vec<String> = refused
        .iter()
        .map(|(st, e)| format!("{st} \"{e}\""))
        .collect();
    refusals.sort();
    refusals.dedup();
    let head = format!(
        "## Render service under load\n\n`manylights serve` (SQLite, one render at a time on both cores, at most {MAX_QUEUED} jobs queued per user), {USERS} users; status requests from {POLLERS} threads on fixed schedules (a new connection each), one third each a job's state, the user's job list and the health check; {clients_n} clients at once upload the Cornell box and submit a `preview` render at {resolution}.\n\n| requests | count | p50 ms | p90 ms | p99 ms | max ms | |\n|---|---|---|---|---|---|---|\n"
    );
    emit(&head);
    report.push_str(&head);
    let rate_of = |p: &Polled| p.latencies.len() as f64 / p.seconds;
    let (idle_rate, busy_rate) = (rate_of(&idle), rate_of(&busy));
    row(
        report,
        "status, idle server (baseline)",
        idle.latencies.len(),
        std::mem::take(&mut idle.latencies),
        &format!("{idle_rate:.0}/s, {} errors", idle.errors),
    );
    row(
        report,
        "status, while rendering and uploading",
        busy.latencies.len(),
        std::mem::take(&mut busy.latencies),
        &format!("{busy_rate:.0}/s, {} errors", busy.errors),
    );
    row(
        report,
        "upload (multipart, loaded and checked)",
        submitted.len(),
        submitted.iter().map(|s| s.upload_s).collect(),
        "",
    );
    row(
        report,
        "job submission",
        submitted.len(),
        submitted
            .iter()
            .filter(|s| s.submit_s > 0.0)
            .map(|s| s.submit_s)
            .collect(),
        "",
    );
    let tail = format!(
        "
{} submissions: {} accepted, of which {done} done and {} failed or cancelled; {} refused cleanly ({}). The last job ended {all_ended:.1} s after the load began: {:.2} renders per second, where one render alone takes {mean_render:.2} s (the rest is loading, queueing and writing).

",
        submitted.len(),
        accepted.len(),
        accepted.len() - done,
        refused.len(),
        if refusals.is_empty() { "none".to_string() } else { refusals.join(", ") },
        done as f64 / all_ended,
    );
    emit(&tail);
    report.push_str(&tail);
    if done != accepted.len() {
        bail!(
            "{} accepted jobs did not finish as done",
            accepted.len() - done
        );
    }
    Ok(())
}
