"use strict";
HMI.start(document.body.dataset.page);
