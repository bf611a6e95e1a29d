//! Setting parameters: one value (its kind, then its declared check), at
//! run time (read-only ones refused), or a batch, each followed by the checks
//! across parameters ([`Config::validate`], in `validate.rs`).

use super::{Config, ParamError, ParamValue, find, unknown};

impl Config {
    /// The value of a declared parameter.
    pub fn get(&self, name: &str) -> Option<ParamValue> {
        find(name).map(|p| p.get(self))
    }

    /// Apply one value to `self` without the checks across parameters.
    fn apply(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        let def = find(name).ok_or_else(|| unknown(name))?;
        if value.kind() != def.kind {
            return Err(ParamError::WrongType {
                key: name.to_string(),
                expected: def.kind,
                got: value.kind(),
                value: value.to_string(),
            });
        }
        def.check
            .check(value)
            .map_err(|r| ParamError::invalid(name, value, r))?;
        (def.set)(self, value).map_err(|r| ParamError::invalid(name, value, r))
    }

    /// Set one parameter, checking it alone and then the whole configuration;
    /// on error `self` is unchanged.
    pub fn set(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        self.set_many(&[(name.to_string(), value.clone())])
    }

    /// Like [`Config::set`], but refuses parameters that may not change at run time.
    pub fn set_at_runtime(&mut self, name: &str, value: &ParamValue) -> Result<(), ParamError> {
        let def = find(name).ok_or_else(|| unknown(name))?;
        if !def.runtime {
            return Err(ParamError::ReadOnly {
                key: name.to_string(),
            });
        }
        self.set(name, value)
    }

    /// Set several parameters at once (a file, or a batch of overrides):
    /// each is checked alone, then the result as a whole.
    /// Every error of the batch is reported, not only the first; the checks
    /// across parameters name the one being set.
    pub fn set_many(&mut self, items: &[(String, ParamValue)]) -> Result<(), ParamError> {
        let mut next = self.clone();
        let mut errors: Vec<ParamError> = items
            .iter()
            .filter_map(|(name, value)| next.apply(name, value).err())
            .collect();
        if errors.is_empty() {
            let names: Vec<&str> = items.iter().map(|(n, _)| n.as_str()).collect();
            errors.extend(next.validate_setting(&names).err());
        }
        match errors.len() {
            0 => {
                *self = next;
                Ok(())
            }
            1 => Err(errors.remove(0)),
            _ => Err(ParamError::Several(errors)),
        }
    }
}
