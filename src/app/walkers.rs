//! The walker picker: the embedded paper walker, the bundles shipped in `assets/walkers/`
//! (listed in its `index.json`; compiled into the desktop app, fetched from the page's
//! `walkers/` folder in the browser, which Trunk copies into `dist/`), and "Open bundle…" (a
//! folder or a `.zip` on the desktop, the bundle's files or one `.zip` in the browser). A
//! chosen bundle is checked as a whole ([`crate::bundle`]: every file made for this walker
//! file, the calibration of this value, a plausible value) before the app switches to it;
//! one that fails leaves the running walker and says why.

use std::io::Read;

use crate::bundle::{Bundle, BundleFiles, files};

/// The five file names of a complete bundle, in the order they are fetched.
pub const BUNDLE_FILES: [&str; 5] = [
    files::WALKER,
    files::GAITS,
    files::VALUE_JSON,
    files::VALUE_BIN,
    files::CALIBRATION,
];

/// The shipped bundles' folder: `assets/walkers/` in the repository, `walkers/` beside
/// the page.
pub const SHIPPED_DIR: &str = "walkers";

/// The list of the shipped bundles in [`SHIPPED_DIR`].
pub const INDEX_FILE: &str = "index.json";

/// `assets/walkers/index.json`: the names of the bundles shipped beside the embedded
/// walker, each a folder of that name.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ShippedIndex {
    walkers: Vec<String>,
}

/// The bundle names of an `index.json`, refusing names that are not a plain folder name.
pub fn parse_index(text: &str) -> Result<Vec<String>, String> {
    let index: ShippedIndex = serde_json::from_str(text).map_err(|e| {
        format!("{SHIPPED_DIR}/{INDEX_FILE}: {e} (expected {{\"walkers\": [\"name\", ...]}})")
    })?;
    for name in &index.walkers {
        let plain = !name.is_empty()
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !plain || name == EMBEDDED_NAME {
            return Err(format!(
                "{SHIPPED_DIR}/{INDEX_FILE}: {name:?} is not a bundle folder name (letters, digits, - and _; not {EMBEDDED_NAME:?})"
            ));
        }
    }
    Ok(index.walkers)
}

/// A shipped bundle compiled into the desktop app: its name and files.
#[cfg(not(target_arch = "wasm32"))]
pub struct Shipped {
    /// The walker file's `name`.
    pub name: &'static str,
    /// `walker.toml`.
    pub walker: &'static str,
    /// `gaits.json`.
    pub gaits: &'static str,
    /// `value.json`.
    pub value_json: &'static str,
    /// `value.bin`.
    pub value_bin: &'static [u8],
    /// `calibration.json`.
    pub calibration: &'static str,
}

#[cfg(not(target_arch = "wasm32"))]
impl Shipped {
    /// The files as a bundle to check.
    pub fn files(&self) -> BundleFiles {
        BundleFiles {
            origin: format!("{} bundle ", self.name),
            walker: self.walker.to_string(),
            gaits: Some(self.gaits.to_string()),
            value: Some((self.value_json.to_string(), self.value_bin.to_vec())),
            calibration: Some(self.calibration.to_string()),
        }
    }
}

/// A shipped bundle, its five files compiled in from `assets/walkers/NAME/`.
#[cfg(not(target_arch = "wasm32"))]
macro_rules! shipped {
    ($name:literal) => {
        Shipped {
            name: $name,
            walker: include_str!(concat!("../../assets/walkers/", $name, "/walker.toml")),
            gaits: include_str!(concat!("../../assets/walkers/", $name, "/gaits.json")),
            value_json: include_str!(concat!("../../assets/walkers/", $name, "/value.json")),
            value_bin: include_bytes!(concat!("../../assets/walkers/", $name, "/value.bin")),
            calibration: include_str!(concat!("../../assets/walkers/", $name, "/calibration.json")),
        }
    };
}

/// The bundles compiled into the desktop app, in `assets/walkers/index.json`'s order (a
/// test keeps the two the same).
#[cfg(not(target_arch = "wasm32"))]
pub const SHIPPED: &[Shipped] = &[shipped!("short-legs"), shipped!("heavy-hip")];

/// The embedded walker's name in the picker.
pub const EMBEDDED_NAME: &str = "paper";

/// The files of a desktop picker choice: the embedded walker or a compiled-in bundle.
#[cfg(not(target_arch = "wasm32"))]
pub fn files_of(name: &str) -> Option<BundleFiles> {
    if name == EMBEDDED_NAME {
        return Some(BundleFiles::embedded());
    }
    SHIPPED.iter().find(|s| s.name == name).map(Shipped::files)
}

/// The largest file a `.zip` may unpack to (a bundle's largest, the gait library, is a few
/// MB): a bound against a malformed or hostile archive.
const ZIP_ENTRY_MAX_BYTES: u64 = 64 << 20;

/// Replaces every `.zip` among `named` by the files it holds (folders inside are ignored:
/// [`files_from_named`] matches by base name).
pub fn expand_zips(named: Vec<(String, Vec<u8>)>) -> Result<Vec<(String, Vec<u8>)>, String> {
    let mut out = Vec::with_capacity(named.len());
    for (name, bytes) in named {
        if !name.to_ascii_lowercase().ends_with(".zip") {
            out.push((name, bytes));
            continue;
        }
        let bad = |e: &dyn std::fmt::Display| format!("{name} is not a readable .zip: {e}");
        let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes)).map_err(|e| bad(&e))?;
        for i in 0..archive.len() {
            let mut entry = archive.by_index(i).map_err(|e| bad(&e))?;
            if !entry.is_file() {
                continue;
            }
            let inner = entry.name().map_err(|e| bad(&e))?.to_string();
            if entry.size() > ZIP_ENTRY_MAX_BYTES {
                return Err(format!(
                    "{name}: {inner} unpacks to {} bytes, more than a bundle file's {ZIP_ENTRY_MAX_BYTES}",
                    entry.size()
                ));
            }
            let mut data = Vec::with_capacity(entry.size() as usize);
            (&mut entry)
                .take(ZIP_ENTRY_MAX_BYTES + 1)
                .read_to_end(&mut data)
                .map_err(|e| bad(&format!("{inner}: {e}")))?;
            out.push((inner, data));
        }
    }
    Ok(out)
}

/// Checks a bundle for the app: complete, and a value that answers plausibly.
pub fn check_for_app(files: BundleFiles) -> Result<Bundle, String> {
    let b = files.check().map_err(|e| e.to_string())?;
    let (Some(lib), Some(v), Some(_)) = (&b.library, &b.value, &b.calibration) else {
        return Err(format!(
            "{}: the app needs a complete bundle ({}, {}, {} + {}, {}); finish it with `gaitreach pipeline`",
            b.origin,
            files::WALKER,
            files::GAITS,
            files::VALUE_JSON,
            files::VALUE_BIN,
            files::CALIBRATION
        ));
    };
    crate::reach::learned::asset::check_plausible(v, lib)
        .map_err(|e| format!("{}: {e}", b.origin))?;
    Ok(b)
}

/// Assembles bundle files from files picked by name (the browser's file chooser, a
/// fetched bundle, a `.zip`): the five names of [`files`], matched by base name; others
/// are ignored. A `.zip` among them is unpacked first ([`expand_zips`]).
pub fn files_from_named(
    origin: &str,
    named: Vec<(String, Vec<u8>)>,
) -> Result<BundleFiles, String> {
    let named = expand_zips(named)?;
    let mut out = BundleFiles {
        origin: format!("{origin} "),
        ..Default::default()
    };
    let text = |name: &str, bytes: Vec<u8>| {
        String::from_utf8(bytes).map_err(|_| format!("{name} is not UTF-8 text"))
    };
    let mut value_json = None;
    let mut value_bin = None;
    let mut walker = None;
    for (name, bytes) in named {
        let base = name.rsplit(['/', '\\']).next().unwrap_or(&name).to_string();
        match base.as_str() {
            files::WALKER => walker = Some(text(&base, bytes)?),
            files::GAITS => out.gaits = Some(text(&base, bytes)?),
            files::VALUE_JSON => value_json = Some(text(&base, bytes)?),
            files::VALUE_BIN => value_bin = Some(bytes),
            files::CALIBRATION => out.calibration = Some(text(&base, bytes)?),
            _ => {}
        }
    }
    out.walker = walker.ok_or_else(|| {
        format!(
            "no {} among the files chosen: pick the bundle's five files ({}) or one .zip of them",
            files::WALKER,
            BUNDLE_FILES.join(", ")
        )
    })?;
    out.value = match (value_json, value_bin) {
        (Some(j), Some(b)) => Some((j, b)),
        (None, None) => None,
        _ => {
            return Err(format!(
                "{} and {} go together: pick both",
                files::VALUE_JSON,
                files::VALUE_BIN
            ));
        }
    };
    Ok(out)
}

/// The picker's state in the controls panel.
#[derive(Default)]
pub struct WalkersUi {
    /// The walker running now.
    pub current: String,
    /// The outcome of the last switch (ok, message).
    pub message: Option<(bool, String)>,
    /// A checked bundle to switch to, for the app to pick up after this frame, with its
    /// value's files (for the page's slice worker to build it again).
    pub ready: Option<(Bundle, Option<super::plugins::ValueSource>)>,
    /// Native: the folder or `.zip` typed.
    pub path: String,
    /// The shipped bundles the picker lists beside the embedded walker (the browser: once
    /// `walkers/index.json` is fetched).
    pub shipped: Vec<String>,
    /// The browser: files being fetched or read, and where they come from.
    #[cfg(target_arch = "wasm32")]
    pending: super::web::FilesSlot,
    #[cfg(target_arch = "wasm32")]
    pending_origin: String,
    /// The browser: `walkers/index.json`, being fetched.
    #[cfg(target_arch = "wasm32")]
    index: super::web::FilesSlot,
}

impl WalkersUi {
    /// The picker for the walker named `current`. In the browser it starts fetching the
    /// shipped bundles' list.
    pub fn new(current: &str) -> Self {
        #[allow(unused_mut)]
        let mut ui = Self {
            current: current.to_string(),
            ..Default::default()
        };
        #[cfg(not(target_arch = "wasm32"))]
        {
            ui.shipped = SHIPPED.iter().map(|s| s.name.to_string()).collect();
        }
        #[cfg(target_arch = "wasm32")]
        super::web::fetch_files(SHIPPED_DIR.into(), vec![INDEX_FILE], ui.index.clone());
        ui
    }

    /// The names the picker offers: the embedded walker, then the shipped bundles.
    pub fn choices(&self) -> Vec<&str> {
        std::iter::once(EMBEDDED_NAME)
            .chain(self.shipped.iter().map(String::as_str))
            .collect()
    }

    /// Checks `files` and queues the bundle, or records why not (the running walker stays).
    pub fn offer(&mut self, files: BundleFiles) {
        let source = match (&files.value, &files.gaits) {
            (Some((json, bin)), Some(gaits)) => Some(super::plugins::ValueSource::Files {
                value_json: json.as_str().into(),
                value_bin: bin.as_slice().into(),
                gaits_json: gaits.as_str().into(),
            }),
            _ => None,
        };
        match check_for_app(files) {
            Ok(b) => {
                self.message = Some((true, format!("loading walker {}", b.name())));
                self.ready = Some((b, source));
            }
            Err(e) => self.refuse(e),
        }
    }

    /// Records why a bundle was not taken; the running walker stays.
    fn refuse(&mut self, why: impl std::fmt::Display) {
        self.message = Some((false, format!("{why} — kept walker {}", self.current)));
    }

    /// Switches to the picker's choice `name`: the embedded walker, or a shipped bundle
    /// (compiled in on the desktop; fetched from `walkers/NAME/` in the browser, offered
    /// once [`Self::poll`] has it).
    pub fn choose(&mut self, name: &str) {
        if name == EMBEDDED_NAME {
            return self.offer(BundleFiles::embedded());
        }
        if !self.shipped.iter().any(|s| s == name) {
            return self.refuse(format!("no shipped walker {name:?}"));
        }
        #[cfg(not(target_arch = "wasm32"))]
        if let Some(f) = files_of(name) {
            self.offer(f);
        }
        #[cfg(target_arch = "wasm32")]
        {
            self.pending_origin = format!("{name} bundle");
            self.message = Some((true, format!("fetching walker {name}…")));
            super::web::fetch_files(
                format!("{SHIPPED_DIR}/{name}"),
                BUNDLE_FILES.to_vec(),
                self.pending.clone(),
            );
        }
    }

    /// Opens the bundle at `path` (desktop): a folder, or a `.zip` of its files.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn open_path(&mut self, path: &std::path::Path) {
        let read = if path.is_file() {
            std::fs::read(path)
                .map_err(|e| format!("cannot read {}: {e}", path.display()))
                .and_then(|bytes| {
                    let origin = path.display().to_string();
                    files_from_named(&origin, vec![(origin.clone(), bytes)])
                })
        } else {
            BundleFiles::read_dir(path).map_err(|e| e.to_string())
        };
        match read {
            Ok(f) => self.offer(f),
            Err(e) => self.refuse(e),
        }
    }

    /// Picks up what the browser finished fetching or reading.
    pub fn poll(&mut self) {
        #[cfg(target_arch = "wasm32")]
        {
            let index = self.index.borrow_mut().take();
            match index.map(|r| {
                r.map_err(|e| e.to_string()).and_then(|mut named| {
                    let (_, bytes) = named.pop().ok_or("empty fetch")?;
                    let text = String::from_utf8(bytes)
                        .map_err(|_| format!("{SHIPPED_DIR}/{INDEX_FILE} is not UTF-8 text"))?;
                    parse_index(&text)
                })
            }) {
                Some(Ok(names)) => self.shipped = names,
                Some(Err(e)) => {
                    self.message = Some((false, format!("no shipped walkers listed: {e}")))
                }
                None => {}
            }
            let taken = self.pending.borrow_mut().take();
            match taken {
                Some(Ok(named)) => match files_from_named(&self.pending_origin, named) {
                    Ok(f) => self.offer(f),
                    Err(e) => self.refuse(e),
                },
                Some(Err(e)) => self.refuse(e),
                None => {}
            }
        }
    }

    /// The picker: the shipped walkers and "Open bundle…".
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Walker");
        let mut chosen = None;
        ui.horizontal_wrapped(|ui| {
            for name in self.choices() {
                if ui
                    .selectable_label(self.current == name, name)
                    .on_hover_text("switch to this walker bundle")
                    .clicked()
                    && self.current != name
                {
                    chosen = Some(name.to_string());
                }
            }
        });
        if let Some(name) = chosen {
            self.choose(&name);
        }
        #[cfg(not(target_arch = "wasm32"))]
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.path)
                    .hint_text("bundle folder or .zip")
                    .desired_width(150.0),
            );
            if ui.button("Open bundle…").clicked() {
                let path = std::path::PathBuf::from(self.path.trim());
                self.open_path(&path);
            }
        });
        #[cfg(target_arch = "wasm32")]
        if ui
            .button("Open bundle…")
            .on_hover_text("choose the bundle's files (walker.toml, gaits.json, value.json, value.bin, calibration.json) or one .zip of them")
            .clicked()
        {
            self.pending_origin = "chosen files".into();
            if let Err(e) = super::web::pick_files(self.pending.clone()) {
                self.message = Some((false, e.to_string()));
            }
        }
        super::assets::outcome_label(ui, self.message.as_ref());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_bundle_checks_for_the_app() {
        for name in WalkersUi::new("paper").choices() {
            let b = check_for_app(files_of(name).unwrap()).unwrap();
            assert_eq!(b.name(), name);
        }
    }

    #[test]
    fn mixed_bundles_are_refused_and_say_why() {
        let mut files = files_of("short-legs").unwrap();
        files.gaits = Some(crate::gait::EMBEDDED_GAITS.to_string());
        let mut ui = WalkersUi::new("paper");
        ui.offer(files);
        assert!(ui.ready.is_none());
        let (ok, msg) = ui.message.unwrap();
        assert!(!ok);
        assert!(
            msg.contains("made for another walker") && msg.contains("kept walker paper"),
            "{msg}"
        );
    }

    #[test]
    fn the_index_lists_the_compiled_in_bundles_and_every_bundle_folder() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/walkers");
        let text = std::fs::read_to_string(dir.join(INDEX_FILE)).unwrap();
        let listed = parse_index(&text).unwrap();
        let compiled: Vec<&str> = SHIPPED.iter().map(|s| s.name).collect();
        assert_eq!(listed, compiled);
        let mut folders: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.path().join(files::WALKER).is_file())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        folders.sort();
        let mut sorted = listed.clone();
        sorted.sort();
        assert_eq!(
            sorted, folders,
            "assets/walkers/index.json must list every bundle folder"
        );
    }

    #[test]
    fn an_index_with_a_path_or_a_bad_shape_is_refused() {
        for bad in [
            r#"{"walkers": ["../etc"]}"#,
            r#"{"walkers": ["paper"]}"#,
            r#"{"walkers": [""]}"#,
            r#"{"bundles": []}"#,
            "not json",
        ] {
            let e = parse_index(bad).unwrap_err();
            assert!(e.contains("index.json"), "{bad}: {e}");
        }
        assert_eq!(
            parse_index(r#"{"walkers": []}"#).unwrap(),
            Vec::<String>::new()
        );
    }

    /// The five files of the short-legs bundle in one `.zip`, under a folder, the value
    /// compressed and the rest stored.
    fn short_legs_zip() -> Vec<u8> {
        use std::io::Write;
        let f = files_of("short-legs").unwrap();
        let (json, bin) = f.value.clone().unwrap();
        let entries: [(&str, Vec<u8>); 5] = [
            (files::WALKER, f.walker.clone().into_bytes()),
            (files::GAITS, f.gaits.clone().unwrap().into_bytes()),
            (files::VALUE_JSON, json.into_bytes()),
            (files::VALUE_BIN, bin),
            (
                files::CALIBRATION,
                f.calibration.clone().unwrap().into_bytes(),
            ),
        ];
        let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        for (name, bytes) in entries {
            let method = if name == files::VALUE_BIN {
                zip::CompressionMethod::Deflated
            } else {
                zip::CompressionMethod::Stored
            };
            let opts = zip::write::SimpleFileOptions::default().compression_method(method);
            w.start_file(format!("short-legs/{name}"), opts).unwrap();
            w.write_all(&bytes).unwrap();
        }
        w.finish().unwrap().into_inner()
    }

    #[test]
    fn a_zip_of_a_bundle_opens_and_a_broken_one_is_refused() {
        let dir = std::env::temp_dir().join(format!("gaitreach-zip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("short-legs.zip");
        std::fs::write(&good, short_legs_zip()).unwrap();
        let mut ui = WalkersUi::new("paper");
        ui.open_path(&good);
        let (b, source) = ui.ready.take().unwrap();
        assert_eq!(b.name(), "short-legs");
        assert!(source.is_some());
        // The browser's path: the chosen .zip among the picked files.
        let f = files_from_named("chosen files", vec![("b.ZIP".into(), short_legs_zip())]).unwrap();
        assert_eq!(check_for_app(f).unwrap().name(), "short-legs");

        let mut cut = short_legs_zip();
        cut.truncate(cut.len() / 2);
        let broken = dir.join("broken.zip");
        std::fs::write(&broken, cut).unwrap();
        let mut ui = WalkersUi::new("paper");
        ui.open_path(&broken);
        assert!(ui.ready.is_none());
        let (ok, msg) = ui.message.unwrap();
        assert!(
            !ok && msg.contains("broken.zip is not a readable .zip"),
            "{msg}"
        );
        assert!(msg.contains("kept walker paper"), "{msg}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn picked_files_are_matched_by_name() {
        let e = BundleFiles::embedded();
        let (j, b) = e.value.clone().unwrap();
        let named = vec![
            ("x/walker.toml".to_string(), e.walker.clone().into_bytes()),
            (
                "gaits.json".to_string(),
                e.gaits.clone().unwrap().into_bytes(),
            ),
            ("value.json".to_string(), j.into_bytes()),
            ("value.bin".to_string(), b),
            (
                "calibration.json".to_string(),
                e.calibration.clone().unwrap().into_bytes(),
            ),
            ("notes.txt".to_string(), b"ignored".to_vec()),
        ];
        let f = files_from_named("picked", named).unwrap();
        assert_eq!(check_for_app(f).unwrap().name(), "paper");
        let err = files_from_named("picked", vec![("value.bin".into(), vec![1])]).unwrap_err();
        assert!(err.contains("walker.toml"), "{err}");
    }
}
