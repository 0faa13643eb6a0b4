# Copyright 2026 The PVTOL node suite authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
A link for the vehicle simulator alone, shared by the tests that drive it by hand.

Imported by path (the tests run with ``--import-mode=importlib``: each puts this folder
on ``sys.path`` first).
"""


class Inbox:
    """A link for the vehicle alone: the test hands it messages, it keeps what it sends."""

    def __init__(self):
        self.inbox, self.sent = [], []

    def send(self, message):
        self.sent.append(message)

    def receive(self):
        out, self.inbox = self.inbox, []
        return out

    def pin(self, address):
        pass

    def close(self):
        pass

    def of(self, kind):
        """Return what it sent of the message type ``kind``."""
        return [m for m in self.sent if m.get_type() == kind]

    def values(self):
        """Return (name, value, type) of each PARAM_VALUE it sent."""
        return [(m.param_id, m.param_value, m.param_type) for m in self.of('PARAM_VALUE')]
