//! The shared library of flexmb's FMUs (`flexmb fmu`): the FMI 2.0 co-simulation functions
//! over a model's solution, stepped by `FixedStepper` (RK4, substeps of at most the archive's
//! `dt` within each communication step; on the generated path `fmi2DoStep` allocates nothing,
//! the generic path's right-hand sides do). The instance reads the
//! model file and the settings from the archive's `resources/` (`model.toml`, `fmu.toml`); the
//! variables are `flexmb::fmu::Variables`, in the order of their value references. Parameters
//! (the model's numbers by path) are set before the initialization ends; at its end the model
//! is built with them, on the generated path where the build has its structure.
//!
//! Every function catches a panic and returns `fmi2Fatal` rather than unwinding into the
//! caller, and reports errors through the master's logger.

#![allow(non_snake_case)]
// The fmi2 functions take the master's raw pointers, as FMI defines them; each checks them.
#![allow(clippy::missing_safety_doc, clippy::not_unsafe_ptr_arg_deref)]

use flexmb::fmu::{Config, Variables};
use flexmb::request::{rk4_stepper, Names, Request, Stepping};
use flexmb_runtime::integrate::FixedStepper;
use flexmb_runtime::model::inputs::Inputs;
use flexmb_runtime::model::{edit, Model};
use flexmb_runtime::output::Snapshots;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Arc;

type Status = c_int;
const OK: Status = 0;
const DISCARD: Status = 2;
const ERROR: Status = 3;
const FATAL: Status = 4;

type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Callbacks {
    logger: Option<Logger>,
    allocate: *const c_void,
    free: *const c_void,
    step_finished: *const c_void,
    environment: *mut c_void,
}

/// A running solution: the stepper, the observer of its outputs, the inputs it adds.
struct Running {
    stepper: FixedStepper,
    observer: Box<dyn Snapshots>,
    inputs: Arc<Inputs>,
    /// The outputs at the stepper's time when `fresh`; formed again on the first read after a
    /// step (in `fmi2GetReal`, so that `fmi2DoStep` neither allocates nor frees).
    outputs: Vec<f64>,
    fresh: bool,
}

struct Instance {
    name: CString,
    logger: Option<Logger>,
    environment: *mut c_void,
    text: String,
    source: PathBuf,
    config: Config,
    vars: Variables,
    /// The parameters' values now (set before the initialization ends).
    parameters: Vec<f64>,
    /// The inputs' values now.
    inputs: Vec<f64>,
    t_start: f64,
    run: Option<Running>,
    /// Whether the initialization has ended (the parameters are fixed).
    initialized: bool,
    /// Whether a step failed (the state is then at the last successful time).
    failed: bool,
}

impl Instance {
    fn log(&self, status: Status, message: &str) {
        if let Some(logger) = self.logger {
            let msg = CString::new(message.replace('\0', " ")).unwrap_or_default();
            let category = c"flexmb";
            // SAFETY: the master's logger, called with its own environment and C strings that
            // outlive the call; "%s" takes the one string argument given.
            unsafe {
                logger(
                    self.environment,
                    self.name.as_ptr(),
                    status,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    msg.as_ptr(),
                );
            }
        }
    }

    fn fail(&self, message: &str) -> Status {
        self.log(ERROR, message);
        ERROR
    }

    /// Builds the model with the parameters set, and its stepper from the start time.
    fn start(&mut self) -> Result<(), String> {
        if self.t_start != 0.0 {
            return Err(format!(
                "the start time is {} s: the model's run starts at 0",
                self.t_start
            ));
        }
        let edits: Vec<(&str, f64)> = (self.vars.parameters.iter())
            .zip(&self.parameters)
            .filter(|((_, file), now)| file.to_bits() != now.to_bits())
            .map(|((p, _), v)| (p.as_str(), *v))
            .collect();
        let text = if edits.is_empty() {
            self.text.clone()
        } else {
            edit::with_numbers(&self.text, &edits)?
        };
        let model = Model::from_str(&text, &self.source).map_err(|e| e.to_string())?;
        let Stepping {
            resolved,
            stepper,
            observer,
            inputs,
        } = rk4_stepper(
            &model,
            &text,
            &Request::new(self.config.solution),
            self.config.dt,
            Names::Keys,
        )
        .map_err(|e| format!("{e:#}"))?;
        self.log(OK, &format!("path: {}", resolved.path_note));
        let run = Running {
            stepper,
            observer,
            inputs,
            outputs: Vec::new(),
            fresh: false,
        };
        self.run = Some(run);
        self.push_inputs();
        Ok(())
    }

    /// The inputs into the running solution.
    fn push_inputs(&self) {
        if let Some(run) = &self.run {
            for (i, v) in self.inputs.iter().enumerate() {
                run.inputs.set(i, *v);
            }
        }
    }

    /// The outputs at the present time; in the initialization, of the model with the
    /// parameters set so far (built for it).
    fn outputs(&mut self) -> Result<&[f64], String> {
        if self.run.is_none() {
            self.start()?;
        }
        let run = self.run.as_mut().expect("started");
        if !run.fresh {
            let bodies = run.observer.snapshot(run.stepper.state());
            run.outputs.clear();
            run.outputs.extend(bodies.iter().flat_map(|b| b.columns()));
            run.fresh = true;
        }
        Ok(&run.outputs)
    }
}

/// Runs `f` on the instance behind `c`, catching a panic.
fn with(c: *mut c_void, f: impl FnOnce(&mut Instance) -> Status) -> Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: `c` is the pointer `fmi2Instantiate` returned (a boxed `Instance`), which the
    // master passes back until `fmi2FreeInstance`, one call at a time.
    let inst = unsafe { &mut *(c as *mut Instance) };
    catch_unwind(AssertUnwindSafe(|| f(inst))).unwrap_or(FATAL)
}

/// A C string argument, or "".
fn text(s: *const c_char) -> String {
    if s.is_null() {
        return String::new();
    }
    // SAFETY: FMI passes NUL-terminated strings.
    unsafe { CStr::from_ptr(s) }.to_string_lossy().into_owned()
}

/// The folder of a `file:` URI (`file:///a/b`, `file:/a/b`, `file://localhost/a/b`,
/// `file:///C:/a/b` on Windows, with `%XX` escapes).
fn folder(uri: &str) -> PathBuf {
    let path = uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"))
        .unwrap_or(uri);
    let path = path.strip_prefix("localhost").unwrap_or(path);
    let bytes = path.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            if let (Some(a), Some(b)) = (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                out.push((a * 16 + b) as u8);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    let mut s = String::from_utf8_lossy(&out).into_owned();
    // `/C:/...`: a Windows drive.
    if s.len() >= 3 && s.as_bytes()[0] == b'/' && s.as_bytes()[2] == b':' {
        s.remove(0);
    }
    PathBuf::from(s)
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    _on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |_| OK)
}

#[no_mangle]
pub extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    kind: c_int,
    guid: *const c_char,
    resources: *const c_char,
    callbacks: *const Callbacks,
    _visible: c_int,
    _logging_on: c_int,
) -> *mut c_void {
    catch_unwind(|| {
        // SAFETY: the master's callbacks, if any, for the instance's life.
        let (logger, environment) = match unsafe { callbacks.as_ref() } {
            Some(cb) => (cb.logger, cb.environment),
            None => (None, std::ptr::null_mut()),
        };
        let mut inst = Instance {
            name: CString::new(text(instance_name)).unwrap_or_default(),
            logger,
            environment,
            text: String::new(),
            source: PathBuf::new(),
            config: Config {
                solution: flexmb_runtime::solution::SolutionKind::Nonlinear,
                dt: 1e-3,
            },
            vars: Variables {
                inputs: Vec::new(),
                n_torques: 0,
                outputs: Vec::new(),
                parameters: Vec::new(),
            },
            parameters: Vec::new(),
            inputs: Vec::new(),
            t_start: 0.0,
            run: None,
            initialized: false,
            failed: false,
        };
        if kind != 1 {
            inst.fail("this FMU is for co-simulation (fmi2CoSimulation) only");
            return std::ptr::null_mut();
        }
        let dir = folder(&text(resources));
        let read = |f: &str| {
            std::fs::read_to_string(dir.join(f))
                .map_err(|e| format!("cannot read {}: {e}", dir.join(f).display()))
        };
        let loaded = (|| -> Result<(), String> {
            inst.text = read("model.toml")?;
            inst.config = Config::from_toml(&read("fmu.toml")?)?;
            inst.source = dir.join("model.toml");
            if flexmb::fmu::guid(&inst.text, &inst.config) != text(guid) {
                return Err(format!(
                    "the GUID {} is not this FMU's: its modelDescription.xml and resources \
                     differ",
                    text(guid)
                ));
            }
            let model = Model::from_str(&inst.text, &inst.source).map_err(|e| e.to_string())?;
            inst.vars = Variables::of(&model, &inst.text, inst.config.solution)?;
            inst.parameters = inst.vars.parameters.iter().map(|(_, v)| *v).collect();
            inst.inputs = vec![0.0; inst.vars.inputs.len()];
            Ok(())
        })();
        match loaded {
            Ok(()) => Box::into_raw(Box::new(inst)) as *mut c_void,
            Err(e) => {
                inst.fail(&e);
                std::ptr::null_mut()
            }
        }
    })
    .unwrap_or(std::ptr::null_mut())
}

#[no_mangle]
pub extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: the box `fmi2Instantiate` made; the master frees it once.
        let _ = catch_unwind(|| drop(unsafe { Box::from_raw(c as *mut Instance) }));
    }
}

#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start: f64,
    _stop_defined: c_int,
    _stop: f64,
) -> Status {
    with(c, |inst| {
        inst.t_start = start;
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    with(c, |_| OK)
}

#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, |inst| {
        let built = match inst.run {
            Some(_) => Ok(()),
            None => inst.start(),
        };
        match built {
            Ok(()) => {
                inst.initialized = true;
                OK
            }
            Err(e) => inst.fail(&e),
        }
    })
}

#[no_mangle]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    with(c, |_| OK)
}

#[no_mangle]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    with(c, |inst| {
        inst.run = None;
        inst.initialized = false;
        inst.failed = false;
        inst.parameters = inst.vars.parameters.iter().map(|(_, v)| *v).collect();
        inst.inputs.iter_mut().for_each(|u| *u = 0.0);
        inst.t_start = 0.0;
        OK
    })
}

/// The value references `vr[..n]` as a slice (`vr` not null, `n > 0`: the callers check).
fn refs<'a>(vr: *const u32, n: usize) -> &'a [u32] {
    // SAFETY: FMI passes `n` value references.
    unsafe { std::slice::from_raw_parts(vr, n) }
}

#[no_mangle]
pub extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const u32, n: usize, value: *mut f64) -> Status {
    with(c, |inst| {
        if n == 0 {
            return OK;
        }
        if vr.is_null() || value.is_null() {
            return inst.fail("fmi2GetReal: a null array");
        }
        let refs = refs(vr, n);
        // SAFETY: FMI passes room for `n` values (not null, checked above).
        let out = unsafe { std::slice::from_raw_parts_mut(value, n) };
        let (first_out, first_par) = (inst.vars.first_output(), inst.vars.first_parameter());
        let n_vars = inst.vars.len();
        for (o, &r) in out.iter_mut().zip(refs) {
            let r = r as usize;
            *o = if r < first_out {
                inst.inputs[r]
            } else if r < first_par {
                match inst.outputs() {
                    Ok(y) => y[r - first_out],
                    Err(e) => return inst.fail(&e),
                }
            } else if r < n_vars {
                inst.parameters[r - first_par]
            } else {
                return inst.fail(&format!("no variable has value reference {r}"));
            };
        }
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const f64,
) -> Status {
    with(c, |inst| {
        if n == 0 {
            return OK;
        }
        if vr.is_null() || value.is_null() {
            return inst.fail("fmi2SetReal: a null array");
        }
        let refs = refs(vr, n);
        // SAFETY: FMI passes `n` values (not null, checked above).
        let values = unsafe { std::slice::from_raw_parts(value, n) };
        let (first_out, first_par) = (inst.vars.first_output(), inst.vars.first_parameter());
        for (&r, &v) in refs.iter().zip(values) {
            let r = r as usize;
            if r < first_out {
                if !v.is_finite() {
                    return inst.fail(&format!("input {} = {v}: not finite", inst.vars.inputs[r]));
                }
                inst.inputs[r] = v;
                inst.push_inputs();
            } else if r < first_par {
                return inst.fail(&format!(
                    "{} is an output: it cannot be set",
                    inst.vars.outputs[r - first_out]
                ));
            } else if r < inst.vars.len() {
                if inst.initialized {
                    return inst.fail(&format!(
                        "parameter {} is fixed once the initialization has ended",
                        inst.vars.parameters[r - first_par].0
                    ));
                }
                if inst.parameters[r - first_par].to_bits() != v.to_bits() {
                    inst.parameters[r - first_par] = v;
                    // Built again with it when the initialization ends (or its outputs are
                    // read before).
                    inst.run = None;
                }
            } else {
                return inst.fail(&format!("no variable has value reference {r}"));
            }
        }
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2DoStep(
    c: *mut c_void,
    current: f64,
    step: f64,
    _no_set_prior_state: c_int,
) -> Status {
    with(c, |inst| {
        if !inst.initialized || inst.failed {
            return inst.fail(if inst.failed {
                "fmi2DoStep after a failed step: the FMU is at its last successful time"
            } else {
                "fmi2DoStep before the initialization has ended"
            });
        }
        let run = inst.run.as_mut().expect("initialized");
        let t = run.stepper.t();
        if (current - t).abs() > 1e-9 * t.abs().max(1.0) {
            let msg = format!("fmi2DoStep at t = {current} s, but the FMU is at t = {t} s");
            return inst.fail(&msg);
        }
        if !(step > 0.0) {
            return inst.fail(&format!("fmi2DoStep with a step of {step} s"));
        }
        run.fresh = false;
        match run.stepper.advance_to(current + step) {
            Ok(()) => OK,
            // The state stays at the start of the failed substep: fmi2Discard, with that time
            // as fmi2LastSuccessfulTime (fmi2GetRealStatus).
            Err(e) => {
                let msg = format!("the run stopped at t = {} s: {e}", run.stepper.t());
                inst.failed = true;
                inst.log(DISCARD, &msg);
                DISCARD
            }
        }
    })
}

#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: *mut c_void) -> Status {
    with(c, |_| ERROR)
}

/// What a master asks that this FMU does not do (integers, booleans, strings: it has none;
/// FMU states, derivatives): `fmi2Error`, logged.
fn unsupported(c: *mut c_void, what: &str) -> Status {
    with(c, |inst| {
        inst.fail(&format!("{what}: this FMU does not provide it"))
    })
}

/// A get or set of `n` integers, booleans or strings: this FMU has none, so only an empty one
/// succeeds.
fn no_variables_of_the_type(c: *mut c_void, n: usize, what: &str) -> Status {
    if n == 0 {
        OK
    } else {
        unsupported(c, what)
    }
}

#[no_mangle]
pub extern "C" fn fmi2GetInteger(c: *mut c_void, _: *const u32, n: usize, _: *mut c_int) -> Status {
    no_variables_of_the_type(c, n, "fmi2GetInteger")
}

#[no_mangle]
pub extern "C" fn fmi2GetBoolean(c: *mut c_void, _: *const u32, n: usize, _: *mut c_int) -> Status {
    no_variables_of_the_type(c, n, "fmi2GetBoolean")
}

#[no_mangle]
pub extern "C" fn fmi2GetString(
    c: *mut c_void,
    _: *const u32,
    n: usize,
    _: *mut *const c_char,
) -> Status {
    no_variables_of_the_type(c, n, "fmi2GetString")
}

#[no_mangle]
pub extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    _: *const u32,
    n: usize,
    _: *const c_int,
) -> Status {
    no_variables_of_the_type(c, n, "fmi2SetInteger")
}

#[no_mangle]
pub extern "C" fn fmi2SetBoolean(
    c: *mut c_void,
    _: *const u32,
    n: usize,
    _: *const c_int,
) -> Status {
    no_variables_of_the_type(c, n, "fmi2SetBoolean")
}

#[no_mangle]
pub extern "C" fn fmi2SetString(
    c: *mut c_void,
    _: *const u32,
    n: usize,
    _: *const *const c_char,
) -> Status {
    no_variables_of_the_type(c, n, "fmi2SetString")
}

#[no_mangle]
pub extern "C" fn fmi2GetFMUstate(c: *mut c_void, _: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2GetFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2SetFMUstate(c: *mut c_void, _: *mut c_void) -> Status {
    unsupported(c, "fmi2SetFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2FreeFMUstate(c: *mut c_void, _: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2FreeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2SerializedFMUstateSize(
    c: *mut c_void,
    _: *mut c_void,
    _: *mut usize,
) -> Status {
    unsupported(c, "fmi2SerializedFMUstateSize")
}

#[no_mangle]
pub extern "C" fn fmi2SerializeFMUstate(
    c: *mut c_void,
    _: *mut c_void,
    _: *mut c_char,
    _: usize,
) -> Status {
    unsupported(c, "fmi2SerializeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2DeSerializeFMUstate(
    c: *mut c_void,
    _: *const c_char,
    _: usize,
    _: *mut *mut c_void,
) -> Status {
    unsupported(c, "fmi2DeSerializeFMUstate")
}

#[no_mangle]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: *mut c_void,
    _: *const u32,
    _: usize,
    _: *const u32,
    _: usize,
    _: *const f64,
    _: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetDirectionalDerivative")
}

#[no_mangle]
pub extern "C" fn fmi2SetRealInputDerivatives(
    c: *mut c_void,
    _: *const u32,
    _: usize,
    _: *const c_int,
    _: *const f64,
) -> Status {
    unsupported(c, "fmi2SetRealInputDerivatives")
}

#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: *mut c_void,
    _: *const u32,
    _: usize,
    _: *const c_int,
    _: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetRealOutputDerivatives")
}

#[no_mangle]
pub extern "C" fn fmi2GetStatus(c: *mut c_void, _: c_int, _: *mut c_int) -> Status {
    with(c, |_| DISCARD)
}

/// `fmi2StatusKind`'s `fmi2LastSuccessfulTime` and `fmi2Terminated`.
const LAST_SUCCESSFUL_TIME: c_int = 2;
const TERMINATED: c_int = 3;

#[no_mangle]
pub extern "C" fn fmi2GetRealStatus(c: *mut c_void, kind: c_int, value: *mut f64) -> Status {
    with(c, |inst| match (inst.run.as_ref(), value.is_null()) {
        (Some(run), false) if kind == LAST_SUCCESSFUL_TIME => {
            // SAFETY: the master's room for one value (fmi2LastSuccessfulTime).
            unsafe { *value = run.stepper.t() };
            OK
        }
        _ => DISCARD,
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetIntegerStatus(c: *mut c_void, _: c_int, _: *mut c_int) -> Status {
    with(c, |_| DISCARD)
}

#[no_mangle]
pub extern "C" fn fmi2GetBooleanStatus(c: *mut c_void, kind: c_int, value: *mut c_int) -> Status {
    with(c, |inst| {
        if kind != TERMINATED || value.is_null() {
            return DISCARD;
        }
        // SAFETY: the master's room for one value.
        unsafe { *value = c_int::from(inst.failed) };
        OK
    })
}

#[no_mangle]
pub extern "C" fn fmi2GetStringStatus(c: *mut c_void, _: c_int, _: *mut *const c_char) -> Status {
    with(c, |_| DISCARD)
}
