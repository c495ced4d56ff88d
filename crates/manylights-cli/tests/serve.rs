//! The render service, end to end: the `manylights serve` binary on an ephemeral loopback
//! port, driven over HTTP by a small client here. SQLite always; PostgreSQL too where
//! `MANYLIGHTS_TEST_POSTGRES` gives a server's URL (`tools/test.sh` starts a throwaway one).

use manylights_serve::client::{Client, Response};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_manylights")
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A running server; killed when dropped.
struct Server {
    child: Child,
    addr: String,
    data: PathBuf,
    database: Option<String>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn token(data: &Path, database: Option<&str>, name: &str) -> String {
    let mut cmd = Command::new(exe());
    cmd.args(["serve", "token", "create", name, "--data"])
        .arg(data);
    if let Some(db) = database {
        cmd.args(["--database", db]);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

fn start(data: &Path, database: Option<&str>, extra: &[&str]) -> Server {
    let mut cmd = Command::new(exe());
    cmd.args(["serve", "--listen", "127.0.0.1:0", "--data"])
        .arg(data)
        .args(["--threads", "2"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    if let Some(db) = database {
        cmd.args(["--database", db]);
    }
    let mut child = cmd.spawn().unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    Server {
        child,
        addr,
        data: data.to_path_buf(),
        database: database.map(str::to_string),
    }
}

impl Server {
    fn client(&self, token: Option<&str>) -> Client {
        Client::new(&self.addr, token)
    }

    fn request(
        &self,
        method: &str,
        path: &str,
        token: Option<&str>,
        headers: &[(&str, &str)],
        body: &[u8],
    ) -> Response {
        self.client(token)
            .request(method, path, headers, body)
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"))
    }

    fn get(&self, path: &str, token: Option<&str>) -> Response {
        self.request("GET", path, token, &[], b"")
    }

    fn post_json(&self, path: &str, token: Option<&str>, body: &serde_json::Value) -> Response {
        self.request(
            "POST",
            path,
            token,
            &[("Content-Type", "application/json")],
            body.to_string().as_bytes(),
        )
    }

    fn upload(
        &self,
        token: Option<&str>,
        files: &[(&str, Vec<u8>)],
        fields: &[(&str, &str)],
    ) -> Response {
        let files: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, b.as_slice())).collect();
        self.client(token)
            .upload(&files, fields)
            .unwrap_or_else(|e| panic!("upload: {e}"))
    }

    /// Waits until job `id` has ended; its last state.
    fn wait(&self, token: &str, id: &str, secs: u64) -> serde_json::Value {
        let t0 = Instant::now();
        loop {
            let j = self.get(&format!("/api/jobs/{id}"), Some(token)).json();
            if ["done", "failed", "cancelled"].contains(&j["state"].as_str().unwrap()) {
                return j;
            }
            assert!(
                t0.elapsed().as_secs() < secs,
                "job {id} did not end in {secs} s: {j}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

fn cbox() -> Vec<u8> {
    std::fs::read(repo().join("scenes/cbox/cbox.xml")).unwrap()
}

fn suzanne_files() -> Vec<(String, Vec<u8>)> {
    let dir = repo().join("scenes/gltf/Suzanne/glTF");
    [
        "Suzanne.gltf",
        "Suzanne.bin",
        "Suzanne_BaseColor.png",
        "Suzanne_MetallicRoughness.png",
    ]
    .iter()
    .map(|f| (format!("suzanne/{f}"), std::fs::read(dir.join(f)).unwrap()))
    .collect()
}

fn tar_gz(entries: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut b = tar::Builder::new(flate2::write::GzEncoder::new(
        Vec::new(),
        flate2::Compression::fast(),
    ));
    for (name, bytes) in entries {
        let mut h = tar::Header::new_gnu();
        h.set_size(bytes.len() as u64);
        h.set_mode(0o644);
        h.set_cksum();
        b.append_data(&mut h, name, bytes.as_slice()).unwrap();
    }
    b.into_inner().unwrap().finish().unwrap()
}

/// A zip whose one entry is named `name` (written raw, so that any name goes in).
fn zip_with(name: &str, bytes: &[u8]) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    w.start_file(
        name,
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored),
    )
    .unwrap();
    w.write_all(bytes).unwrap();
    w.finish().unwrap().into_inner()
}

/// Everything a user does, and every bad request answered as it should be.
fn exercise(server: &Server, alice: &str, bob: &str) {
    // liveness and the API description need no token
    assert_eq!(server.get("/api/health", None).status, 200);
    let spec = server.get("/api/openapi.json", None);
    assert_eq!(spec.status, 200);
    assert!(spec.json()["paths"]["/api/jobs"].is_object());
    let page = server.get("/", None);
    assert_eq!(page.status, 200);
    assert!(String::from_utf8_lossy(&page.body).contains("render gallery"));

    // no token, a wrong token
    let r = server.get("/api/jobs", None);
    assert_eq!(r.status, 401, "{}", r.error());
    assert!(r.error().contains("token"));
    assert_eq!(server.get("/api/jobs", Some("mlt_nope")).status, 401);
    assert_eq!(
        server.upload(None, &[("cbox.xml", cbox())], &[]).status,
        401
    );

    // uploads: one file, several files with folders, a bundle
    let r = server.upload(
        Some(alice),
        &[("cbox.xml", cbox())],
        &[("name", "Cornell box")],
    );
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    let scene = r.json();
    let scene_id = scene["id"].as_str().unwrap().to_string();
    assert_eq!(scene["name"], "Cornell box");
    assert!(scene["info"]["triangles"].as_u64().unwrap() > 0);
    let files = suzanne_files();
    let parts: Vec<(&str, Vec<u8>)> = files.iter().map(|(n, b)| (n.as_str(), b.clone())).collect();
    let r = server.upload(Some(alice), &parts, &[]);
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["file"], "suzanne/Suzanne.gltf");
    let r = server.upload(Some(alice), &[("suzanne.tar.gz", tar_gz(&files))], &[]);
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    let r = server.upload(
        Some(alice),
        &[("cbox.zip", zip_with("box/cbox.xml", &cbox()))],
        &[],
    );
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["file"], "box/cbox.xml");

    // bad uploads: each a JSON error with its status, nothing kept
    let scenes_before = std::fs::read_dir(server.data.join("scenes"))
        .unwrap()
        .count();
    let bad = [
        (server.upload(Some(alice), &[("notes.txt", b"hello".to_vec())], &[]), 422, "no scene file"),
        (server.upload(Some(alice), &[("broken.xml", b"<scene version='3.0.0'><shape type='obj'><string name='filename' value='missing.obj'/></shape>".to_vec())], &[]), 422, "does not load"),
        (server.upload(Some(alice), &[("../evil.xml", cbox())], &[]), 400, ".."),
        (server.upload(Some(alice), &[("/etc/evil.xml", cbox())], &[]), 400, "absolute"),
        (server.upload(Some(alice), &[("slip.zip", zip_with("../../evil.xml", &cbox()))], &[]), 400, ".."),
        (server.upload(Some(alice), &[("bad.zip", b"PK not really".to_vec())], &[]), 422, "not a zip"),
        (server.upload(Some(alice), &[("a.xml", cbox()), ("b.xml", cbox())], &[]), 422, "several scene files"),
        (server.upload(Some(alice), &[("cbox.xml", cbox())], &[("colour", "red")]), 400, "unknown form field"),
    ];
    for (r, status, words) in bad {
        assert_eq!(
            r.status,
            status,
            "{words}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert!(r.error().contains(words), "{words}: {}", r.error());
    }
    // a tar with a symbolic link
    let mut b = tar::Builder::new(Vec::new());
    let mut h = tar::Header::new_gnu();
    h.set_entry_type(tar::EntryType::Symlink);
    h.set_size(0);
    b.append_link(&mut h, "scene.xml", "/etc/passwd").unwrap();
    let r = server.upload(Some(alice), &[("link.tar", b.into_inner().unwrap())], &[]);
    assert_eq!(r.status, 422, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.error().contains("link"));
    assert_eq!(
        std::fs::read_dir(server.data.join("scenes"))
            .unwrap()
            .count(),
        scenes_before
    );
    assert!(!server.data.join("../evil.xml").exists() && !Path::new("/etc/evil.xml").exists());
    assert_eq!(
        std::fs::read_dir(server.data.join("tmp")).unwrap().count(),
        0,
        "uploads leave nothing behind"
    );

    // bad jobs
    let bad_jobs = [
        (
            server.request(
                "POST",
                "/api/jobs",
                Some(alice),
                &[("Content-Type", "application/json")],
                b"{not json",
            ),
            400,
            "not valid JSON",
        ),
        (
            server.post_json(
                "/api/jobs",
                Some(alice),
                &serde_json::json!({"scene": scene_id, "colour": 1}),
            ),
            400,
            "unknown field `colour`",
        ),
        (
            server.post_json(
                "/api/jobs",
                Some(alice),
                &serde_json::json!({"scene": scene_id, "quality": "ultra"}),
            ),
            400,
            "unknown quality 'ultra'",
        ),
        (
            server.post_json(
                "/api/jobs",
                Some(alice),
                &serde_json::json!({"scene": scene_id, "resolution": "100000x100000"}),
            ),
            400,
            "resolution 100000x100000",
        ),
        (
            server.post_json(
                "/api/jobs",
                Some(alice),
                &serde_json::json!({"scene": scene_id, "time": -1}),
            ),
            400,
            "time -1",
        ),
        (
            server.post_json(
                "/api/jobs",
                Some(alice),
                &serde_json::json!({"scene": scene_id, "integrator": "magic"}),
            ),
            400,
            "unknown integrator",
        ),
        (
            server.post_json(
                "/api/jobs",
                Some(alice),
                &serde_json::json!({"scene": "0000"}),
            ),
            404,
            "no scene '0000'",
        ),
    ];
    for (r, status, words) in bad_jobs {
        assert_eq!(
            r.status,
            status,
            "{words}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert!(r.error().contains(words), "{words}: {}", r.error());
    }
    let r = server.post_json(
        "/api/jobs",
        Some(alice),
        &serde_json::json!({"scene": scene_id, "quality": "ultra"}),
    );
    assert_eq!(r.json()["field"], "quality");

    // a job, submitted twice with one idempotency key
    let req = serde_json::json!({"scene": scene_id, "quality": "preview", "resolution": "48x48", "seed": 7});
    let body = req.to_string();
    let headers = [
        ("Content-Type", "application/json"),
        ("Idempotency-Key", "k-1"),
    ];
    let first = server.request("POST", "/api/jobs", Some(alice), &headers, body.as_bytes());
    assert_eq!(
        first.status,
        201,
        "{}",
        String::from_utf8_lossy(&first.body)
    );
    let again = server.request("POST", "/api/jobs", Some(alice), &headers, body.as_bytes());
    assert_eq!(again.status, 200);
    let id = first.json()["id"].as_str().unwrap().to_string();
    assert_eq!(again.json()["id"].as_str().unwrap(), id);
    let other = serde_json::json!({"scene": scene_id, "quality": "draft"}).to_string();
    assert_eq!(
        server
            .request("POST", "/api/jobs", Some(alice), &headers, other.as_bytes())
            .status,
        422
    );

    // its events: state first, progress, and the end
    let events = server.get(&format!("/api/jobs/{id}/events"), Some(alice));
    assert_eq!(events.status, 200);
    assert!(events.headers.contains("text/event-stream"));
    let text = String::from_utf8_lossy(&events.body);
    assert!(text.starts_with("event: state"), "{text}");
    assert!(text.contains("\"state\":\"done\""), "{text}");
    let job = server.wait(alice, &id, 120);
    assert_eq!(job["state"], "done", "{job}");
    assert_eq!(job["progress"], 1.0);
    assert!(job["result"]["seconds"].as_f64().unwrap() > 0.0);
    let png = server.get(&format!("/api/jobs/{id}/image.png"), Some(alice));
    assert_eq!(png.status, 200);
    assert_eq!(&png.body[..4], b"\x89PNG");
    let exr = server.get(&format!("/api/jobs/{id}/image.exr"), Some(alice));
    assert_eq!(exr.status, 200);
    assert_eq!(
        server
            .get(&format!("/api/jobs/{id}/thumb.png"), Some(alice))
            .status,
        200
    );
    assert_eq!(
        server
            .get(&format!("/api/jobs/{id}/preview.png"), Some(alice))
            .status,
        200
    );

    // the service's image is the command line's for the same settings, bit for bit
    let dir = tempfile::tempdir().unwrap();
    let served = dir.path().join("served.exr");
    std::fs::write(&served, &exr.body).unwrap();
    let cli = dir.path().join("cli.exr");
    let st = Command::new(exe())
        .args(["render"])
        .arg(repo().join("scenes/cbox/cbox.xml"))
        .args([
            "--quality",
            "preview",
            "--res",
            "48x48",
            "--seed",
            "7",
            "--threads",
            "2",
            "-o",
        ])
        .arg(&cli)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let a = manylights::image::Image::read(&served, true).unwrap();
    let b = manylights::image::Image::read(&cli, true).unwrap();
    assert_eq!(
        a.pixels, b.pixels,
        "the service's image differs from the CLI's"
    );

    // re-render at another resolution
    let r = server.post_json(
        &format!("/api/jobs/{id}/rerender"),
        Some(alice),
        &serde_json::json!({"resolution": "32x24"}),
    );
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));
    let rr = r.json();
    assert_eq!(rr["parent"].as_str().unwrap(), id);
    assert_eq!(rr["request"]["quality"], "preview");
    let rr_id = rr["id"].as_str().unwrap().to_string();
    let done = server.wait(alice, &rr_id, 120);
    assert_eq!(done["result"]["resolution"], serde_json::json!([32, 24]));

    // cancel: a queued or running job stops, and has no image
    let slow = server.post_json("/api/jobs", Some(alice), &serde_json::json!({"scene": scene_id, "integrator": "path", "spp": 4096, "resolution": "256x256"}));
    let slow_id = slow.json()["id"].as_str().unwrap().to_string();
    let r = server.request(
        "POST",
        &format!("/api/jobs/{slow_id}/cancel"),
        Some(alice),
        &[],
        b"",
    );
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.json()["state"], "cancelled");
    assert_eq!(server.wait(alice, &slow_id, 60)["state"], "cancelled");
    let r = server.get(&format!("/api/jobs/{slow_id}/image.png"), Some(alice));
    assert_eq!(r.status, 409);
    assert!(r.error().contains("cancelled"));
    assert_eq!(
        server
            .request(
                "POST",
                &format!("/api/jobs/{slow_id}/cancel"),
                Some(alice),
                &[],
                b""
            )
            .status,
        409
    );

    // isolation: bob sees none of alice's scenes and jobs, on any endpoint
    let jobs = server.get("/api/jobs", Some(bob)).json();
    assert_eq!(jobs["jobs"].as_array().unwrap().len(), 0);
    assert_eq!(
        server.get("/api/scenes", Some(bob)).json()["scenes"]
            .as_array()
            .unwrap()
            .len(),
        0
    );
    for path in [
        format!("/api/scenes/{scene_id}"),
        format!("/api/jobs/{id}"),
        format!("/api/jobs/{id}/events"),
        format!("/api/jobs/{id}/image.png"),
        format!("/api/jobs/{id}/image.exr"),
        format!("/api/jobs/{id}/thumb.png"),
        format!("/api/jobs/{id}/preview.png"),
    ] {
        let r = server.get(&path, Some(bob));
        assert_eq!(
            r.status,
            404,
            "{path}: {}",
            String::from_utf8_lossy(&r.body)
        );
    }
    for path in [
        format!("/api/jobs/{id}/cancel"),
        format!("/api/jobs/{id}/rerender"),
    ] {
        assert_eq!(
            server
                .post_json(&path, Some(bob), &serde_json::json!({}))
                .status,
            404,
            "{path}"
        );
    }
    let r = server.post_json(
        "/api/jobs",
        Some(bob),
        &serde_json::json!({"scene": scene_id}),
    );
    assert_eq!(r.status, 404);
    // bob's own idempotency keys are his
    let b1 = server
        .upload(Some(bob), &[("cbox.xml", cbox())], &[])
        .json();
    let r = server.request(
        "POST",
        "/api/jobs",
        Some(bob),
        &headers,
        serde_json::json!({"scene": b1["id"], "quality": "preview", "resolution": "16x16"})
            .to_string()
            .as_bytes(),
    );
    assert_eq!(r.status, 201, "{}", String::from_utf8_lossy(&r.body));

    // alice's list has her jobs, newest first
    let list = server.get("/api/jobs", Some(alice)).json();
    assert_eq!(list["jobs"].as_array().unwrap().len(), 3);
    assert_eq!(list["jobs"][0]["id"].as_str().unwrap(), slow_id);
    assert_eq!(server.get("/api/nothing", Some(alice)).status, 404);
}

#[test]
fn service_with_sqlite_serves_renders_and_refuses_bad_requests() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let alice = token(&data, None, "alice");
    let bob = token(&data, None, "bob");
    let server = start(&data, None, &[]);
    exercise(&server, &alice, &bob);
}

#[test]
fn service_with_postgres_serves_renders_and_refuses_bad_requests() {
    let Ok(url) = std::env::var("MANYLIGHTS_TEST_POSTGRES") else {
        eprintln!("MANYLIGHTS_TEST_POSTGRES is not set: tools/test.sh runs this test on a throwaway PostgreSQL server");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let alice = token(&data, Some(&url), "alice");
    let bob = token(&data, Some(&url), "bob");
    let server = start(&data, Some(&url), &[]);
    exercise(&server, &alice, &bob);
}

#[test]
fn service_limits_answer_413_and_open_mode_needs_no_token() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let server = start(
        &data,
        None,
        &[
            "--open",
            "--max-upload",
            "1",
            "--max-unpacked",
            "1",
            "--max-side",
            "64",
            "--max-queued",
            "3",
        ],
    );
    let big = vec![b' '; 3 << 20];
    let r = server.upload(None, &[("big.xml", big)], &[]);
    assert_eq!(r.status, 413, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.error().contains("MiB"));
    // a zip bomb: a small archive that unpacks past the limit
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    w.start_file("bomb.xml", zip::write::SimpleFileOptions::default())
        .unwrap();
    w.write_all(&vec![b' '; 4 << 20]).unwrap();
    let bomb = w.finish().unwrap().into_inner();
    assert!(bomb.len() < 100_000);
    let r = server.upload(None, &[("bomb.zip", bomb)], &[]);
    assert_eq!(r.status, 413, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.error().contains("unpacked"));
    let s = server.upload(None, &[("cbox.xml", cbox())], &[]).json();
    let r = server.post_json(
        "/api/jobs",
        None,
        &serde_json::json!({"scene": s["id"], "resolution": "65x65"}),
    );
    assert_eq!(r.status, 400);
    let a = server.post_json("/api/jobs", None, &serde_json::json!({"scene": s["id"], "integrator": "path", "spp": 4096, "resolution": "64x64"}));
    assert_eq!(a.status, 201);
    // seven submissions at the same moment, two places left: two queued, five refused
    let statuses: Vec<u16> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..7)
            .map(|_| {
                sc.spawn(|| {
                    server
                        .post_json(
                            "/api/jobs",
                            None,
                            &serde_json::json!({"scene": s["id"], "quality": "preview"}),
                        )
                        .status
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(
        statuses.iter().filter(|&&c| c == 201).count(),
        2,
        "{statuses:?}"
    );
    assert_eq!(
        statuses.iter().filter(|&&c| c == 429).count(),
        5,
        "{statuses:?}"
    );
    let r = server.post_json(
        "/api/jobs",
        None,
        &serde_json::json!({"scene": s["id"], "quality": "preview"}),
    );
    assert_eq!(r.status, 429, "{}", String::from_utf8_lossy(&r.body));
    assert!(
        r.error().contains("3 jobs are queued or rendering"),
        "{}",
        r.error()
    );
    assert_eq!(server.get("/api/me", None).json()["name"], "local");
}

#[test]
fn a_job_rendering_when_the_server_is_killed_completes_after_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let alice = token(&data, None, "alice");
    let mut server = start(&data, None, &[]);
    let s = server
        .upload(Some(&alice), &[("cbox.xml", cbox())], &[])
        .json();
    let r = server.post_json("/api/jobs", Some(&alice), &serde_json::json!({"scene": s["id"], "integrator": "path", "spp": 64, "resolution": "128x128"}));
    let id = r.json()["id"].as_str().unwrap().to_string();
    let t0 = Instant::now();
    loop {
        let j = server.get(&format!("/api/jobs/{id}"), Some(&alice)).json();
        if j["state"] == "running" && j["progress"].as_f64().unwrap() > 0.0 {
            break;
        }
        assert!(t0.elapsed().as_secs() < 60, "the job did not start: {j}");
        std::thread::sleep(Duration::from_millis(50));
    }
    // killed without a word, mid-render
    server.child.kill().unwrap();
    server.child.wait().unwrap();
    assert!(!data.join("jobs").join(&id).join("image.png").exists());
    let (d, db) = (server.data.clone(), server.database.clone());
    drop(server);
    let server = start(&d, db.as_deref(), &[]);
    let j = server.wait(&alice, &id, 180);
    assert_eq!(j["state"], "done", "{j}");
    assert_eq!(j["attempts"], 2);
    let png = server.get(&format!("/api/jobs/{id}/image.png"), Some(&alice));
    assert_eq!(png.status, 200);
    let img = manylights::image::Image::decode(&png.body, false, Path::new("x.png")).unwrap();
    assert_eq!((img.width, img.height), (128, 128));

    // stopped politely (SIGTERM) mid-render: the job goes back to the queue, that try not
    // counted, and completes after the next start
    let r = server.post_json("/api/jobs", Some(&alice), &serde_json::json!({"scene": s["id"], "integrator": "path", "spp": 1024, "resolution": "128x128", "seed": 2}));
    let id = r.json()["id"].as_str().unwrap().to_string();
    let t0 = Instant::now();
    while server.get(&format!("/api/jobs/{id}"), Some(&alice)).json()["state"] != "running" {
        assert!(t0.elapsed().as_secs() < 60, "the job did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut server = server;
    let term = Command::new("kill")
        .args(["-TERM", &server.child.id().to_string()])
        .status()
        .unwrap();
    assert!(term.success());
    let code = server.child.wait().unwrap();
    assert!(code.success(), "the server ended with {code}");
    assert!(
        !server
            .data
            .join("jobs")
            .join(&id)
            .join("image.png")
            .exists(),
        "the job ended before the server was stopped"
    );
    let (d, db) = (server.data.clone(), server.database.clone());
    drop(server);
    let server = start(&d, db.as_deref(), &[]);
    let j = server.wait(&alice, &id, 180);
    assert_eq!(j["state"], "done", "{j}");
    assert_eq!(j["attempts"], 1, "{j}");
}
