//! The walker picker: the bundles shipped with the app (compiled in), and "Open bundle…"
//! (a folder on the desktop, the bundle's files in the browser). A chosen bundle is checked
//! as a whole ([`crate::bundle`]: every file made for this walker file, the calibration of
//! this value, a plausible value) before the app switches to it; one that fails leaves the
//! running walker and says why.

use crate::bundle::{Bundle, BundleFiles, files};

/// A bundle shipped with the app: its name and files (compiled in).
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

/// The bundles shipped beside the embedded paper walker (`assets/walkers/NAME/`).
pub const SHIPPED: &[Shipped] = &[shipped!("short-legs"), shipped!("heavy-hip")];

/// The embedded walker's name in the picker.
pub const EMBEDDED_NAME: &str = "paper";

/// The names the picker offers: the embedded walker, then the shipped bundles.
pub fn choices() -> Vec<&'static str> {
    std::iter::once(EMBEDDED_NAME)
        .chain(SHIPPED.iter().map(|s| s.name))
        .collect()
}

/// The files of a picker choice.
pub fn files_of(name: &str) -> Option<BundleFiles> {
    if name == EMBEDDED_NAME {
        return Some(BundleFiles::embedded());
    }
    SHIPPED.iter().find(|s| s.name == name).map(Shipped::files)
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

/// Assembles bundle files from files picked by name (the browser's file chooser): the
/// five names of [`files`]; others are ignored.
pub fn files_from_named(
    origin: &str,
    named: Vec<(String, Vec<u8>)>,
) -> Result<BundleFiles, String> {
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
            "no {} among the files chosen: pick the bundle's five files ({}, {}, {}, {}, {})",
            files::WALKER,
            files::WALKER,
            files::GAITS,
            files::VALUE_JSON,
            files::VALUE_BIN,
            files::CALIBRATION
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
    /// A checked bundle to switch to, for the app to pick up after this frame.
    pub ready: Option<Bundle>,
    /// Native: the folder typed.
    pub path: String,
    #[cfg(target_arch = "wasm32")]
    pending: super::web::FilesSlot,
}

impl WalkersUi {
    /// The picker for the walker named `current`.
    pub fn new(current: &str) -> Self {
        Self {
            current: current.to_string(),
            ..Default::default()
        }
    }

    /// Checks `files` and queues the bundle, or records why not (the running walker stays).
    pub fn offer(&mut self, files: BundleFiles) {
        match check_for_app(files) {
            Ok(b) => {
                self.message = Some((true, format!("loading walker {}", b.name())));
                self.ready = Some(b);
            }
            Err(e) => self.message = Some((false, format!("{e} — kept walker {}", self.current))),
        }
    }

    /// Picks up files the browser finished reading.
    pub fn poll(&mut self) {
        #[cfg(target_arch = "wasm32")]
        {
            let taken = self.pending.borrow_mut().take();
            match taken {
                Some(Ok(named)) => match files_from_named("chosen files", named) {
                    Ok(f) => self.offer(f),
                    Err(e) => {
                        self.message = Some((false, format!("{e} — kept walker {}", self.current)))
                    }
                },
                Some(Err(e)) => self.message = Some((false, e.to_string())),
                None => {}
            }
        }
    }

    /// The picker: the shipped walkers and "Open bundle…".
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Walker");
        let mut chosen = None;
        ui.horizontal_wrapped(|ui| {
            for name in choices() {
                if ui
                    .selectable_label(self.current == name, name)
                    .on_hover_text("switch to this walker bundle")
                    .clicked()
                    && self.current != name
                {
                    chosen = Some(name);
                }
            }
        });
        if let Some(files) = chosen.and_then(files_of) {
            self.offer(files);
        }
        #[cfg(not(target_arch = "wasm32"))]
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.path)
                    .hint_text("bundle folder")
                    .desired_width(150.0),
            );
            if ui.button("Open bundle…").clicked() {
                let dir = std::path::PathBuf::from(self.path.trim());
                match BundleFiles::read_dir(&dir) {
                    Ok(f) => self.offer(f),
                    Err(e) => {
                        self.message = Some((false, format!("{e} — kept walker {}", self.current)))
                    }
                }
            }
        });
        #[cfg(target_arch = "wasm32")]
        if ui
            .button("Open bundle…")
            .on_hover_text("choose the bundle's files: walker.toml, gaits.json, value.json, value.bin, calibration.json")
            .clicked()
            && let Err(e) = super::web::pick_files(self.pending.clone())
        {
            self.message = Some((false, e.to_string()));
        }
        super::assets::outcome_label(ui, self.message.as_ref());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_bundle_checks_for_the_app() {
        for name in choices() {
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
