//! The node's parameters as the ROS 2 plumbing sees them: the engine's
//! [`Config`] is what parameter files are applied to ([`ros::param_file`](crate::ros::param_file)).

use crate::ros::param_file;
use compliant_pivot_core::params::{self, Config, ParamError, ParamValue};

impl param_file::Parameters for Config {
    type Error = ParamError;

    fn declares(&self, name: &str) -> bool {
        params::find(name).is_some()
    }

    fn set_many(&mut self, items: &[(String, ParamValue)]) -> Result<(), ParamError> {
        Config::set_many(self, items)
    }

    fn file_error(file: &str, reason: String) -> ParamError {
        ParamError::File {
            file: file.to_string(),
            reason,
        }
    }
}
